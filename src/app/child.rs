//! A child process that never outlives its command: killed when the guard drops (any early
//! return or error), and, through `PR_SET_PDEATHSIG`, by the kernel if this process dies
//! without unwinding (SIGKILL, a crash). Spawn it from the main thread: the kernel signals the
//! child when the thread that forked it exits.

use std::io::Read;
use std::process::{Child, Command, ExitStatus, Stdio};

/// The guard.
pub(crate) struct ChildGuard {
    child: Option<Child>,
    stdout: Option<std::thread::JoinHandle<String>>,
}

impl ChildGuard {
    /// Spawn `cmd` (its stdout, if piped, is collected on a thread).
    pub(crate) fn spawn(cmd: &mut Command) -> std::io::Result<Self> {
        Self::start(cmd, None)
    }

    /// Spawn `cmd` with `input` on its stdin (written on a thread, then closed).
    pub(crate) fn spawn_with_stdin(cmd: &mut Command, input: Vec<u8>) -> std::io::Result<Self> {
        Self::start(cmd, Some(input))
    }

    fn start(cmd: &mut Command, input: Option<Vec<u8>>) -> std::io::Result<Self> {
        use std::os::unix::process::CommandExt;
        // SAFETY: prctl is async-signal-safe; no allocation or locking between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(
                    libc::PR_SET_PDEATHSIG,
                    libc::SIGKILL as libc::c_ulong,
                    0,
                    0,
                    0,
                ) != 0
                {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent may already be gone between fork and prctl.
                if libc::getppid() == 1 {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let mut child = cmd
            .stdin(if input.is_some() {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .spawn()?;
        if let (Some(bytes), Some(mut stdin)) = (input, child.stdin.take()) {
            std::thread::spawn(move || {
                use std::io::Write;
                let _ = stdin.write_all(&bytes);
            });
        }
        let stdout = child.stdout.take().map(|mut out| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = out.read_to_string(&mut s);
                s
            })
        });
        Ok(Self {
            child: Some(child),
            stdout,
        })
    }

    /// The exit status if it has ended.
    pub(crate) fn try_wait(&mut self) -> std::io::Result<Option<ExitStatus>> {
        match self.child.as_mut() {
            Some(c) => c.try_wait(),
            None => Ok(None),
        }
    }

    /// Kill it now and reap it.
    pub(crate) fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// What it wrote to stdout (after it ended or was killed).
    pub(crate) fn take_stdout(&mut self) -> String {
        self.kill();
        self.stdout
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default()
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.kill();
    }
}
