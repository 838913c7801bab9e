//! Logs go through tracing to stderr. Under systemd (`JOURNAL_STREAM` names our stderr) each
//! line starts with a `<N>` syslog priority, which journald turns into the entry's priority,
//! and carries no timestamp or colour (the journal has both). Elsewhere: plain terminal lines.

use std::fmt;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::EnvFilter;

use crate::config::LogLevel;

/// `JOURNAL_STREAM=<dev>:<inode>` of the stream systemd connected; parsed, pure.
pub fn parse_journal_stream(v: &str) -> Option<(u64, u64)> {
    let (d, i) = v.split_once(':')?;
    Some((d.trim().parse().ok()?, i.trim().parse().ok()?))
}

/// True when stderr is the journal stream systemd set up (not merely inherited by a child
/// whose stderr was redirected elsewhere).
pub fn stderr_is_journal() -> bool {
    let Some((dev, ino)) = std::env::var("JOURNAL_STREAM")
        .ok()
        .as_deref()
        .and_then(parse_journal_stream)
    else {
        return false;
    };
    // SAFETY: fstat on fd 2 into a zeroed stat buffer.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    if unsafe { libc::fstat(2, &mut st) } != 0 {
        return false;
    }
    st.st_dev as u64 == dev && st.st_ino as u64 == ino
}

/// Colour codes only for a person at a terminal: a log file or a pipe gets plain text.
pub fn stderr_is_terminal() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
}

/// Logging for the command-line tools (everything but the service): stderr, `RUST_LOG`
/// over `default_level`, colour only on a terminal.
pub fn init_tool(default_level: &str) {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(stderr_is_terminal())
        .try_init();
}

pub fn syslog_priority(l: &Level) -> u8 {
    match *l {
        Level::ERROR => 3,
        Level::WARN => 4,
        Level::INFO => 6,
        _ => 7,
    }
}

struct JournalLine<F>(F);

impl<S, N, F> FormatEvent<S, N> for JournalLine<F>
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
    F: FormatEvent<S, N>,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut w: Writer<'_>,
        e: &Event<'_>,
    ) -> fmt::Result {
        write!(w, "<{}>", syslog_priority(e.metadata().level()))?;
        self.0.format_event(ctx, w, e)
    }
}

/// Installs the global subscriber; `RUST_LOG` overrides the configured level. Returns
/// whether logs go to the journal.
pub fn init(level: LogLevel) -> bool {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level.name()));
    let journal = stderr_is_journal();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let result = if journal {
        let inner = tracing_subscriber::fmt::format()
            .without_time()
            .with_ansi(false)
            .with_level(false);
        builder
            .with_ansi(false)
            .event_format(JournalLine(inner))
            .try_init()
    } else {
        builder.with_ansi(stderr_is_terminal()).try_init()
    };
    // Already installed (tests calling twice): keep the first one.
    let _ = result;
    journal
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journal_stream_parses_dev_and_inode() {
        assert_eq!(parse_journal_stream("8:123456"), Some((8, 123456)));
        assert_eq!(parse_journal_stream("8"), None);
        assert_eq!(parse_journal_stream("a:b"), None);
        assert_eq!(syslog_priority(&Level::ERROR), 3);
        assert_eq!(syslog_priority(&Level::TRACE), 7);
    }
}
