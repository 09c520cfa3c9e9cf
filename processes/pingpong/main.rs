//! dp-pingpong: the echo side of `dp bench`'s raw iceoryx2 ping-pong, and (`dp-pingpong ring`)
//! a process of its hand-over ring (the kernel's floor); both started by `dp bench`.

fn main() -> std::process::ExitCode {
    if std::env::args().nth(1).as_deref() == Some("ring") {
        return dp_pipeline::ring::peer_main(std::env::args().skip(2));
    }
    dp_pipeline::bench::peer_main()
}
