//! The key table: one list of bindings drives both the dispatch of key presses and the help
//! overlay (and the footer's hints), so the two cannot disagree.

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

/// The screens, in tab order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tab {
    Main,
    Gains,
    Latency,
    Tuning,
}

impl Tab {
    pub const ALL: [Tab; 4] = [Tab::Main, Tab::Gains, Tab::Latency, Tab::Tuning];

    pub fn title(self) -> &'static str {
        match self {
            Tab::Main => "1 Main",
            Tab::Gains => "2 Gains",
            Tab::Latency => "3 Latency",
            Tab::Tuning => "4 Tuning",
        }
    }

    pub fn index(self) -> usize {
        Tab::ALL.iter().position(|t| *t == self).unwrap_or(0)
    }
}

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Quit,
    ToggleHelp,
    CloseHelp,
    NextTab,
    PrevTab,
    ShowTab(Tab),
    Freeze,
    PauseSim,
    Faster,
    Slower,
    ChartWindow,
    Up,
    Down,
    Left,
    Right,
    StepUp,
    StepDown,
    FineUp,
    FineDown,
    Edit,
    Apply,
    Save,
    Revert,
    BarsSource,
    QualityWindow,
    SuggestOmega,
    SeekBack,
    SeekForward,
    Type,
    Erase,
    Commit,
    Cancel,
}

/// Where a binding applies. Dispatch tries the active scopes in order; the first match wins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    /// Even while typing a value.
    Always,
    /// While the help overlay is open.
    Help,
    /// While typing a value into a gain cell.
    Typing,
    /// On the gains tab.
    Gains,
    /// On the latency tab.
    Latency,
    /// Everywhere else (also under the help overlay).
    Global,
}

impl Scope {
    pub fn title(self) -> &'static str {
        match self {
            Scope::Always => "Always",
            Scope::Help => "Help",
            Scope::Typing => "Typing a value",
            Scope::Gains => "Gains tab",
            Scope::Latency => "Latency tab",
            Scope::Global => "Everywhere",
        }
    }
}

/// A key a binding listens to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// A character, with or without Shift.
    Char(char),
    /// A non-character key without Ctrl or Alt.
    Code(KeyCode),
    /// Ctrl and a character.
    Ctrl(char),
    /// Any character of a number: digits, `.`, `-`, `+`, `e`.
    NumberChar,
}

impl Key {
    fn matches(self, ev: &KeyEvent) -> bool {
        let ctrl_alt = ev.modifiers.intersects(KeyModifiers::CONTROL | KeyModifiers::ALT);
        match (self, ev.code) {
            (Key::Char(c), KeyCode::Char(k)) => !ctrl_alt && c == k,
            (Key::Ctrl(c), KeyCode::Char(k)) => ev.modifiers.contains(KeyModifiers::CONTROL) && c == k,
            (Key::NumberChar, KeyCode::Char(k)) => !ctrl_alt && (k.is_ascii_digit() || ".-+eE".contains(k)),
            (Key::Code(c), code) => !ctrl_alt && c == code,
            _ => false,
        }
    }

    pub fn label(self) -> String {
        match self {
            Key::Char(' ') => "Space".into(),
            Key::Char(c) => c.to_string(),
            Key::Ctrl(c) => format!("Ctrl-{}", c.to_ascii_uppercase()),
            Key::NumberChar => "0-9 . - + e".into(),
            Key::Code(code) => match code {
                KeyCode::Up => "↑".into(),
                KeyCode::Down => "↓".into(),
                KeyCode::Left => "←".into(),
                KeyCode::Right => "→".into(),
                KeyCode::Enter => "Enter".into(),
                KeyCode::Esc => "Esc".into(),
                KeyCode::Tab => "Tab".into(),
                KeyCode::BackTab => "Shift-Tab".into(),
                KeyCode::Backspace => "Backspace".into(),
                other => format!("{other:?}"),
            },
        }
    }
}

/// One line of the key table.
#[derive(Debug, Clone, Copy)]
pub struct Binding {
    pub scope: Scope,
    pub keys: &'static [Key],
    pub command: Command,
    pub help: &'static str,
    /// Short text for the footer, if the binding is worth a hint there.
    pub hint: Option<&'static str>,
}

const fn bind(scope: Scope, keys: &'static [Key], command: Command, help: &'static str) -> Binding {
    Binding {
        scope,
        keys,
        command,
        help,
        hint: None,
    }
}

const fn hint(b: Binding, hint: &'static str) -> Binding {
    Binding { hint: Some(hint), ..b }
}

use Key::{Char, Code, Ctrl};

/// Every key binding.
pub const BINDINGS: &[Binding] = &[
    bind(Scope::Always, &[Ctrl('c')], Command::Quit, "quit"),
    hint(
        bind(
            Scope::Help,
            &[Code(KeyCode::Esc)],
            Command::CloseHelp,
            "close this help",
        ),
        "close",
    ),
    hint(
        bind(Scope::Typing, &[Key::NumberChar], Command::Type, "type the new value"),
        "type",
    ),
    bind(
        Scope::Typing,
        &[Code(KeyCode::Backspace)],
        Command::Erase,
        "erase a character",
    ),
    hint(
        bind(
            Scope::Typing,
            &[Code(KeyCode::Enter)],
            Command::Commit,
            "set the cell (a finite number only)",
        ),
        "set",
    ),
    hint(
        bind(Scope::Typing, &[Code(KeyCode::Esc)], Command::Cancel, "cancel typing"),
        "cancel",
    ),
    bind(
        Scope::Gains,
        &[Code(KeyCode::Up), Char('k')],
        Command::Up,
        "select the cell above",
    ),
    bind(
        Scope::Gains,
        &[Code(KeyCode::Down), Char('j')],
        Command::Down,
        "select the cell below",
    ),
    bind(
        Scope::Gains,
        &[Code(KeyCode::Left), Char('h')],
        Command::Left,
        "select the cell to the left",
    ),
    bind(
        Scope::Gains,
        &[Code(KeyCode::Right), Char('l')],
        Command::Right,
        "select the cell to the right",
    ),
    hint(
        bind(
            Scope::Gains,
            &[Char('+'), Char('=')],
            Command::StepUp,
            "step +10 % (a switch: next setting)",
        ),
        "step",
    ),
    bind(
        Scope::Gains,
        &[Char('-')],
        Command::StepDown,
        "step −10 % (a switch: previous setting)",
    ),
    bind(Scope::Gains, &[Char('>'), Char('.')], Command::FineUp, "fine step +1 %"),
    bind(
        Scope::Gains,
        &[Char('<'), Char(',')],
        Command::FineDown,
        "fine step −1 %",
    ),
    hint(
        bind(
            Scope::Gains,
            &[Code(KeyCode::Enter)],
            Command::Edit,
            "type a value (a switch: next setting)",
        ),
        "edit",
    ),
    hint(
        bind(
            Scope::Gains,
            &[Char('a')],
            Command::Apply,
            "apply: send the gains to the observer",
        ),
        "apply",
    ),
    hint(
        bind(
            Scope::Gains,
            &[Char('s')],
            Command::Save,
            "save to the gain file, keeping comments",
        ),
        "save",
    ),
    hint(
        bind(
            Scope::Gains,
            &[Char('r')],
            Command::Revert,
            "revert the edits to the gains in use",
        ),
        "revert",
    ),
    hint(
        bind(
            Scope::Latency,
            &[Char('c')],
            Command::BarsSource,
            "bars: last N seconds / cumulative",
        ),
        "bars",
    ),
    hint(
        bind(
            Scope::Global,
            &[Char('q')],
            Command::Quit,
            "quit (stops a pipeline the TUI started)",
        ),
        "quit",
    ),
    hint(
        bind(
            Scope::Global,
            &[Char('?')],
            Command::ToggleHelp,
            "show / hide this help",
        ),
        "help",
    ),
    hint(
        bind(Scope::Global, &[Code(KeyCode::Tab)], Command::NextTab, "next tab"),
        "tab",
    ),
    bind(
        Scope::Global,
        &[Code(KeyCode::BackTab)],
        Command::PrevTab,
        "previous tab",
    ),
    bind(Scope::Global, &[Char('1')], Command::ShowTab(Tab::Main), "main screen"),
    bind(Scope::Global, &[Char('2')], Command::ShowTab(Tab::Gains), "gain editor"),
    bind(
        Scope::Global,
        &[Char('3')],
        Command::ShowTab(Tab::Latency),
        "latency histograms",
    ),
    bind(
        Scope::Global,
        &[Char('4')],
        Command::ShowTab(Tab::Tuning),
        "tuning: quality figures, gain versions, the sea's spectrum",
    ),
    bind(
        Scope::Global,
        &[Char('v')],
        Command::QualityWindow,
        "quality-figure window 30/60/300 s",
    ),
    bind(
        Scope::Global,
        &[Char('o')],
        Command::SuggestOmega,
        "draft ω_o = ω̂_p (the sea's peak) where significant",
    ),
    bind(Scope::Global, &[Char('{')], Command::SeekBack, "replay: seek −60 s"),
    bind(Scope::Global, &[Char('}')], Command::SeekForward, "replay: seek +60 s"),
    hint(
        bind(
            Scope::Global,
            &[Char('f'), Char(' ')],
            Command::Freeze,
            "freeze / unfreeze the charts",
        ),
        "freeze",
    ),
    hint(
        bind(
            Scope::Global,
            &[Char('p')],
            Command::PauseSim,
            "pause / resume the simulation",
        ),
        "pause",
    ),
    hint(
        bind(Scope::Global, &[Char(']')], Command::Faster, "simulation speed ×2"),
        "speed",
    ),
    bind(Scope::Global, &[Char('[')], Command::Slower, "simulation speed ÷2"),
    bind(
        Scope::Global,
        &[Char('w')],
        Command::ChartWindow,
        "chart window 30/60/120/300/600 s",
    ),
];

/// The first binding of the active `scopes` (in order) that listens to `ev`. Only key presses
/// count: repeats and releases (reported by some terminals) are ignored.
pub fn dispatch(scopes: &[Scope], ev: &KeyEvent) -> Option<&'static Binding> {
    if ev.kind != KeyEventKind::Press {
        return None;
    }
    scopes.iter().find_map(|s| {
        BINDINGS
            .iter()
            .find(|b| b.scope == *s && b.keys.iter().any(|k| k.matches(ev)))
    })
}

/// The keys of a binding as the help shows them: `↑/k`.
pub fn keys_label(b: &Binding) -> String {
    b.keys.iter().map(|k| k.label()).collect::<Vec<_>>().join("/")
}

/// The help, grouped by scope: (scope title, [(keys, what they do)]).
pub fn help_sections() -> Vec<(&'static str, Vec<(String, &'static str)>)> {
    let order = [
        Scope::Global,
        Scope::Gains,
        Scope::Typing,
        Scope::Latency,
        Scope::Help,
        Scope::Always,
    ];
    order
        .iter()
        .map(|s| {
            let lines = BINDINGS
                .iter()
                .filter(|b| b.scope == *s)
                .map(|b| (keys_label(b), b.help))
                .collect();
            (s.title(), lines)
        })
        .collect()
}

/// Footer hints for the active scopes: `q quit`, `? help`, ….
pub fn hints(scopes: &[Scope]) -> Vec<(String, &'static str)> {
    scopes
        .iter()
        .flat_map(|s| BINDINGS.iter().filter(move |b| b.scope == *s))
        .filter_map(|b| b.hint.map(|h| (b.keys[0].label(), h)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::crossterm::event::KeyEventState;

    fn press(code: KeyCode) -> KeyEvent {
        KeyEvent::new(code, KeyModifiers::NONE)
    }

    #[test]
    fn scopes_are_tried_in_order() {
        let plus = press(KeyCode::Char('+'));
        assert_eq!(
            dispatch(&[Scope::Gains, Scope::Global], &plus).map(|b| b.command),
            Some(Command::StepUp)
        );
        assert_eq!(dispatch(&[Scope::Global], &plus).map(|b| b.command), None);
        let q = press(KeyCode::Char('q'));
        assert_eq!(dispatch(&[Scope::Always, Scope::Typing], &q).map(|b| b.command), None);
        let one = press(KeyCode::Char('1'));
        assert_eq!(
            dispatch(&[Scope::Always, Scope::Typing], &one).map(|b| b.command),
            Some(Command::Type)
        );
        let ctrl_c = KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL);
        assert_eq!(
            dispatch(&[Scope::Always, Scope::Typing], &ctrl_c).map(|b| b.command),
            Some(Command::Quit)
        );
        assert_eq!(
            dispatch(&[Scope::Latency, Scope::Global], &press(KeyCode::Char('c'))).map(|b| b.command),
            Some(Command::BarsSource)
        );
    }

    #[test]
    fn repeats_and_releases_are_ignored() {
        let mut ev = press(KeyCode::Char('q'));
        ev.kind = KeyEventKind::Repeat;
        assert!(dispatch(&[Scope::Global], &ev).is_none());
        ev.kind = KeyEventKind::Release;
        assert!(dispatch(&[Scope::Global], &ev).is_none());
        let shifted = KeyEvent {
            code: KeyCode::Char('?'),
            modifiers: KeyModifiers::SHIFT,
            kind: KeyEventKind::Press,
            state: KeyEventState::NONE,
        };
        assert_eq!(
            dispatch(&[Scope::Global], &shifted).map(|b| b.command),
            Some(Command::ToggleHelp)
        );
    }

    #[test]
    fn no_key_is_bound_twice_in_one_scope() {
        for (i, a) in BINDINGS.iter().enumerate() {
            for b in &BINDINGS[i + 1..] {
                if a.scope == b.scope {
                    for k in a.keys {
                        assert!(!b.keys.contains(k), "{k:?} twice in {:?}", a.scope);
                    }
                }
            }
        }
    }

    /// The key table as docs/tui.md prints it.
    fn markdown() -> String {
        let mut s = String::from("| where | keys | what |\n|---|---|---|\n");
        for (title, items) in help_sections() {
            for (keys, what) in items {
                s.push_str(&format!("| {title} | `{keys}` | {what} |\n"));
            }
        }
        s
    }

    #[test]
    fn the_docs_print_this_key_table() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/tui.md")).unwrap();
        let (begin, end) = ("<!-- keys:begin -->\n", "<!-- keys:end -->");
        let start = doc.find(begin).expect("docs/tui.md has the keys markers") + begin.len();
        let stop = doc[start..].find(end).expect("an end marker") + start;
        assert_eq!(
            &doc[start..stop],
            markdown(),
            "docs/tui.md's key table is out of date; it should read:\n{}",
            markdown()
        );
    }

    #[test]
    fn every_binding_is_in_the_help() {
        let n: usize = help_sections().iter().map(|(_, l)| l.len()).sum();
        assert_eq!(n, BINDINGS.len());
    }
}
