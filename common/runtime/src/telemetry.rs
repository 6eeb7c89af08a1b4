//! Tracing set-up shared by every process: RUST_LOG filters (default `info`), plain text on
//! stderr (the supervisor sends each child's stderr to its log file).
use tracing_subscriber::EnvFilter;

pub fn init() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_ansi(false).try_init();
    // iceoryx2 logs on its own console logger: warnings and errors only, unless asked.
    if std::env::var_os("IOX2_LOG_LEVEL").is_none() {
        aura_bus::iceoryx2::prelude::set_log_level(aura_bus::iceoryx2::prelude::LogLevel::Warn);
    }
}
