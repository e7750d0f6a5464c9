//! `hoistsim inject`: one request to one running plant over its unix socket
//! ([`crate::scenario::socket`]): a fault with its parameters, the undo of a kind, a claim of
//! command authority, or the list of plants. The answer names the plant that gave it.

use super::{Error, Result};
use crate::scenario::socket::{self, Reply};
use std::path::PathBuf;

/// `hoistsim inject KIND [key=value ...]`, `inject undo KIND`, `inject claim N`,
/// `inject list`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Event kind (payload, rope-stiffness, rope-damping, brake-fade, encoder-freeze,
    /// encoder-drift, load-cell-stuck, load-cell-offset, command-drop, command-delay,
    /// command-corrupt, plant-frame-drop, bus-off, controller-silence, emergency-stop), or
    /// `undo KIND`, `claim CLIENT` (command authority for that client), `list` (the plants).
    pub(crate) kind: String,
    /// Parameters as key=value (e.g. duration_s=2, cabin=1, end=wheel); for `undo` the kind,
    /// for `claim` the client number.
    pub(crate) params: Vec<String>,
    /// The plant's socket (default: the only running plant's, see --pid).
    #[arg(long, conflicts_with = "pid")]
    pub(crate) socket: Option<PathBuf>,
    /// The plant with this process id (its default socket).
    #[arg(long)]
    pub(crate) pid: Option<u32>,
    /// Print the plant's answer as the JSON line it sent.
    #[arg(long)]
    pub(crate) json: bool,
}

/// The plant to talk to: `--socket`, `--pid`, or the only live one.
fn target(a: &Args) -> Result<PathBuf> {
    if let Some(s) = &a.socket {
        return Ok(s.clone());
    }
    if let Some(pid) = a.pid {
        return Ok(socket::socket_of(pid));
    }
    let live = socket::live_sockets();
    match live.len() {
        0 => Err(Error::Io {
            what: format!(
                "no running plant serves injections in {} (is `hoistsim run` or `demo` running, without --no-inject? give --socket PATH for another place)",
                socket::default_dir().display()
            ),
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        }),
        1 => Ok(live[0].1.clone()),
        _ => Err(Error::Usage(format!(
            "{} plants are running; say which with --pid: {}",
            live.len(),
            describe_all(&live)
        ))),
    }
}

fn describe_all(live: &[(u32, PathBuf)]) -> String {
    live.iter()
        .map(|(pid, p)| match socket::send(p, "info = true") {
            Ok(r) => describe(&r),
            Err(_) => format!("pid {pid}"),
        })
        .collect::<Vec<_>>()
        .join("; ")
}

fn describe(r: &Reply) -> String {
    format!(
        "pid {} running {:?} since {}",
        r.plant.pid, r.plant.config, r.plant.started_utc
    )
}

/// The request line of the command line's words.
pub fn request_line(kind: &str, params: &[String]) -> std::result::Result<String, String> {
    match kind {
        "undo" => match params {
            [k] => Ok(format!("undo = {}", toml::Value::String(k.clone()))),
            _ => Err("`inject undo KIND`: one fault kind, e.g. `inject undo brake-fade`".into()),
        },
        "claim" => match params {
            [n] => n
                .parse::<u16>()
                .map(|n| format!("claim = {n}"))
                .map_err(|_| format!("`inject claim CLIENT`: {n:?} is not a client number")),
            _ => Err("`inject claim CLIENT`: one client number, e.g. `inject claim 2`".into()),
        },
        _ => super::inject_line(kind, params),
    }
}

/// Send the request; print the answer; exit 1 when the plant refused it.
pub fn exec(a: Args) -> Result<super::Ended> {
    if a.kind == "list" {
        let live = socket::live_sockets();
        if live.is_empty() {
            println!(
                "no running plant serves injections in {}",
                socket::default_dir().display()
            );
        }
        for (pid, p) in &live {
            match socket::send(p, "info = true") {
                Ok(r) => println!("{} ({})", describe(&r), p.display()),
                Err(e) => println!("pid {pid}: {e}"),
            }
        }
        return Ok(super::Ended::Pass);
    }
    let line = request_line(&a.kind, &a.params).map_err(Error::Usage)?;
    let path = target(&a)?;
    let r = socket::send(&path, &line).map_err(Error::io(format!(
        "sending the request to {}",
        path.display()
    )))?;
    if a.json {
        println!("{}", serde_json::to_string(&r).unwrap_or_default());
    } else {
        println!(
            "{}: {} ({})",
            if r.ok { "ok" } else { "refused" },
            r.message,
            describe(&r)
        );
    }
    Ok(if r.ok {
        super::Ended::Pass
    } else {
        super::Ended::Failed
    })
}
