//! What every tauflow binary does the same way at its edges: logs to standard error (plain
//! when not on a terminal; `RUST_LOG` overrides the level, default `info` and `zenoh=warn`),
//! and a clean stop on Ctrl-C or SIGTERM.

use std::io::IsTerminal;

/// Installs the log subscriber.
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}

/// Completes on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
    let terminated = async {
        match term.as_mut() {
            Some(t) => {
                t.recv().await;
            }
            None => std::future::pending().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = terminated => {}
    }
}

/// Runs `work` as a task of the runtime instead of on the thread that blocks on it: on a
/// runtime of one worker, the thread that runs the binary's loop is the one that waits on
/// its sockets and timers, so a wake-up is one thread's, not the I/O thread's and then the
/// main thread's (two switches a message, and the second one's latency, in every loop that
/// answers a message). The binaries' `main` is `#[tokio::main(worker_threads = 1)]`: zenoh
/// runs on runtimes of its own, and refuses tokio's current-thread scheduler. A panic in
/// `work` goes on as a panic.
pub async fn on_worker<F>(work: F) -> F::Output
where
    F: std::future::Future + Send + 'static,
    F::Output: Send + 'static,
{
    match tokio::spawn(work).await {
        Ok(output) => output,
        Err(error) => match error.try_into_panic() {
            Ok(panic) => std::panic::resume_unwind(panic),
            Err(error) => panic!("the binary's task was cancelled: {error}"),
        },
    }
}
