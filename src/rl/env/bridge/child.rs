//! The bridge's Python child process: spawning it, framed reads that notice its exit instead of
//! blocking forever, the tail of its stderr for error messages, and kill-and-reap on drop.

use std::collections::VecDeque;
use std::ffi::OsString;
use std::io::{self, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Bytes of the child's stderr kept for error messages (the newest ones).
const STDERR_KEEP: usize = 16 * 1024;
/// Lines of that tail quoted in an error.
const STDERR_TAIL_LINES: usize = 30;
/// Largest frame payload accepted: far above any flat observation the trainer can feed, small
/// enough that a corrupted length cannot make us allocate gigabytes.
pub const MAX_PAYLOAD: usize = 64 << 20;
/// How often a wait for the child's answer checks whether the child is still alive.
const POLL_SLICE_MS: i32 = 500;

/// Why talking to the child failed.
#[derive(Debug, thiserror::Error)]
pub enum ChildError {
    #[error("cannot start the Python interpreter `{}`: {source}", interpreter.display())]
    Spawn {
        interpreter: PathBuf,
        source: io::Error,
    },
    #[error("the Python child exited ({status}){}", tail_suffix(stderr_tail))]
    Died { status: String, stderr_tail: String },
    #[error(
        "the Python child gave no answer within {secs} s{}",
        tail_suffix(stderr_tail)
    )]
    Timeout { secs: u64, stderr_tail: String },
    #[error("pipe to the Python child: {0}")]
    Io(io::Error),
    #[error("malformed frame from the Python child: {0}")]
    Protocol(String),
}

fn tail_suffix(tail: &str) -> String {
    if tail.trim().is_empty() {
        "; its stderr was empty".to_string()
    } else {
        format!("; its stderr ended with:\n{tail}")
    }
}

/// The newest bytes of the child's stderr, filled by a reader thread.
#[derive(Default)]
struct StderrTail {
    state: Mutex<(VecDeque<u8>, bool)>,
    closed: Condvar,
}

impl StderrTail {
    fn push(&self, chunk: &[u8]) {
        let mut g = self.state.lock().unwrap_or_else(|p| p.into_inner());
        g.0.extend(chunk);
        let excess = g.0.len().saturating_sub(STDERR_KEEP);
        g.0.drain(..excess);
    }

    fn close(&self) {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).1 = true;
        self.closed.notify_all();
    }

    /// Wait up to `limit` for the child to close stderr, then return its last lines.
    fn tail(&self, limit: Duration) -> String {
        let g = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let (g, _) = self
            .closed
            .wait_timeout_while(g, limit, |s| !s.1)
            .unwrap_or_else(|p| p.into_inner());
        let bytes: Vec<u8> = g.0.iter().copied().collect();
        let text = String::from_utf8_lossy(&bytes);
        let lines: Vec<&str> = text.trim_end().lines().collect();
        let from = lines.len().saturating_sub(STDERR_TAIL_LINES);
        lines[from..].join("\n")
    }
}

/// A running child: its pipes, a read buffer, and the stderr tail.
pub struct Child {
    process: std::process::Child,
    stdin: std::process::ChildStdin,
    stdout: std::process::ChildStdout,
    buf: Vec<u8>,
    /// Unconsumed bytes are `buf[start..end]`.
    start: usize,
    end: usize,
    /// The payload of the last frame read is `buf[payload_at..start]`.
    payload_at: usize,
    stderr: Arc<StderrTail>,
    reply_timeout: Duration,
}

impl Child {
    /// Start `interpreter -c script args...` with piped stdin/stdout/stderr, in its own process
    /// group so that a terminal's Ctrl-C reaches only the parent (the child then sees end of
    /// input and exits).
    pub fn spawn(
        interpreter: &Path,
        script: &str,
        args: &[OsString],
        reply_timeout: Duration,
    ) -> Result<Child, ChildError> {
        let mut process = Command::new(interpreter)
            .arg("-c")
            .arg(script)
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0)
            .spawn()
            .map_err(|source| ChildError::Spawn {
                interpreter: interpreter.to_path_buf(),
                source,
            })?;
        let (Some(stdin), Some(stdout), Some(mut err)) = (
            process.stdin.take(),
            process.stdout.take(),
            process.stderr.take(),
        ) else {
            let _ = process.kill();
            let _ = process.wait();
            return Err(ChildError::Io(io::Error::other("child pipes missing")));
        };
        let stderr = Arc::new(StderrTail::default());
        let sink = Arc::clone(&stderr);
        // Detached on purpose: it ends at the child's end of stderr.
        std::thread::Builder::new()
            .name("gym-bridge-stderr".into())
            .spawn(move || {
                let mut chunk = [0u8; 4096];
                loop {
                    match err.read(&mut chunk) {
                        Ok(0) | Err(_) => break,
                        Ok(n) => sink.push(&chunk[..n]),
                    }
                }
                sink.close();
            })
            .map_err(ChildError::Io)?;
        Ok(Child {
            process,
            stdin,
            stdout,
            buf: vec![0; 4096],
            start: 0,
            end: 0,
            payload_at: 0,
            stderr,
            reply_timeout,
        })
    }

    /// How long later answers may take.
    pub fn set_reply_timeout(&mut self, limit: Duration) {
        self.reply_timeout = limit;
    }

    /// The child's process id (for diagnostics and tests).
    pub fn pid(&self) -> u32 {
        self.process.id()
    }

    /// Send one request (written with a single `write` where the pipe allows).
    pub fn send(&mut self, bytes: &[u8]) -> Result<(), ChildError> {
        match self.stdin.write_all(bytes) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Err(self.died()),
            Err(e) => Err(ChildError::Io(e)),
        }
    }

    /// Read the next frame, `[tag u8][len u32 LE][payload]`, and return its tag; the payload
    /// is `payload()` until the next read.
    pub fn recv(&mut self) -> Result<u8, ChildError> {
        let deadline = Instant::now() + self.reply_timeout;
        self.fill(5, deadline)?;
        let h = &self.buf[self.start..self.start + 5];
        let tag = h[0];
        let len = u32::from_le_bytes([h[1], h[2], h[3], h[4]]) as usize;
        if len > MAX_PAYLOAD {
            return Err(ChildError::Protocol(format!(
                "frame of {len} bytes (limit {MAX_PAYLOAD})"
            )));
        }
        self.fill(5 + len, deadline)?;
        self.payload_at = self.start + 5;
        self.start = self.payload_at + len;
        Ok(tag)
    }

    /// The payload of the last frame `recv` returned.
    pub fn payload(&self) -> &[u8] {
        &self.buf[self.payload_at..self.start]
    }

    /// Make at least `need` unconsumed bytes available, waiting no later than `deadline`.
    fn fill(&mut self, need: usize, deadline: Instant) -> Result<(), ChildError> {
        if self.end - self.start >= need {
            return Ok(());
        }
        if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
            self.payload_at = 0;
        }
        if self.buf.len() < need {
            self.buf.resize(need.max(2 * self.buf.len()), 0);
        }
        while self.end < need {
            self.wait_readable(deadline)?;
            match self.stdout.read(&mut self.buf[self.end..]) {
                Ok(0) => return Err(self.died()),
                Ok(n) => self.end += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(ChildError::Io(e)),
            }
        }
        Ok(())
    }

    /// Block until stdout is readable (data or end of file), checking between short waits that
    /// the child still runs: a child that exits while something else holds its stdout open, or
    /// that hangs, must not hang the trainer.
    fn wait_readable(&mut self, deadline: Instant) -> Result<(), ChildError> {
        let fd = self.stdout.as_raw_fd();
        loop {
            let mut pfd = libc::pollfd {
                fd,
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd, count 1.
            let rc = unsafe { libc::poll(&mut pfd, 1, POLL_SLICE_MS) };
            if rc > 0 {
                return Ok(());
            }
            if rc < 0 {
                let e = io::Error::last_os_error();
                if e.kind() == io::ErrorKind::Interrupted {
                    continue;
                }
                return Err(ChildError::Io(e));
            }
            if let Ok(Some(_)) = self.process.try_wait() {
                return Err(self.died());
            }
            if Instant::now() >= deadline {
                return Err(ChildError::Timeout {
                    secs: self.reply_timeout.as_secs(),
                    stderr_tail: self.stderr.tail(Duration::ZERO),
                });
            }
        }
    }

    /// The child is gone (or going): reap it (killing it if it lingers) and describe its end.
    fn died(&mut self) -> ChildError {
        let status = self.reap(Duration::from_secs(2));
        ChildError::Died {
            status: status.map_or_else(|| "status unknown".into(), describe_status),
            stderr_tail: self.stderr.tail(Duration::from_secs(1)),
        }
    }

    fn reap(&mut self, grace: Duration) -> Option<ExitStatus> {
        let until = Instant::now() + grace;
        loop {
            match self.process.try_wait() {
                Ok(Some(s)) => return Some(s),
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(10)),
                _ => {
                    let _ = self.process.kill();
                    return self.process.wait().ok();
                }
            }
        }
    }
}

fn describe_status(s: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => s.to_string(),
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        // Kill, then wait: the child never outlives its env and never stays a zombie.
        let _ = self.process.kill();
        let _ = self.process.wait();
    }
}
