//! A fixed-capacity UTF-8 text field for payloads (no heap: shared memory holds only plain data).

use iceoryx2::prelude::ZeroCopySend;

#[derive(Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct FixedText<const N: usize> {
    len: u32,
    bytes: [u8; N],
}

impl<const N: usize> FixedText<N> {
    /// Stores `s`, cut at a character boundary if it does not fit.
    pub fn new(s: &str) -> Self {
        let mut end = s.len().min(N);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0u8; N];
        bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        Self { len: end as u32, bytes }
    }

    pub fn as_str(&self) -> &str {
        let n = (self.len as usize).min(N);
        std::str::from_utf8(&self.bytes[..n]).unwrap_or("")
    }
}

impl<const N: usize> Default for FixedText<N> {
    fn default() -> Self {
        Self { len: 0, bytes: [0; N] }
    }
}

impl<const N: usize> std::fmt::Debug for FixedText<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_and_cuts_at_char_boundaries() {
        assert_eq!(FixedText::<16>::new("observer").as_str(), "observer");
        assert_eq!(FixedText::<4>::new("ψψψ").as_str(), "ψψ");
    }
}
