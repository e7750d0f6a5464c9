//! The console's HTTP side: the sampler that turns the loop's live view into JSON at 25 Hz
//! and keeps the whole-run history, and the routes (see the module above).

use super::guard::{self, Allowed};
use super::{assets, info::Info, ConsoleSources, HISTORY_HZ, HISTORY_S, MAX_BODY_BYTES};
use super::{MAX_STREAMS, SAMPLE_HZ};
use crate::rt::action::Origin;
use crate::rt::hooks::{TripControl, TripRequest};
use crate::rt::snapshot::{LiveView, SnapshotCell};
use crate::rt::stats::{Counters, SharedCounters};
use crate::scenario::live::Injector;
use axum::extract::{DefaultBodyLimit, Request, State as AxState};
use axum::http::{header, HeaderMap, StatusCode};
use axum::middleware::Next;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Declares the history row as a subset of [`LiveView`]'s fields: the struct and its
/// conversion follow from the names, so a row can only hold what the view holds, under the
/// view's names (the page reads live samples and history rows with the same code).
macro_rules! history_row {
    ($($name:ident: $ty:ty,)+) => {
        /// One history sample (5 Hz): the live view's fields of the strip charts.
        #[derive(Debug, Clone, Copy, PartialEq, Serialize)]
        pub(crate) struct HistoryRow {
            $(#[doc = concat!("[`LiveView::", stringify!($name), "`].")] pub $name: $ty,)+
        }
        impl From<&LiveView> for HistoryRow {
            fn from(v: &LiveView) -> Self {
                Self { $($name: v.$name,)+ }
            }
        }
    };
}

history_row! {
    t_s: f64,
    cabin_depth_m: [f64; 2],
    sensed_depth_m: [f64; 2],
    cabin_velocity_m_s: [f64; 2],
    tension_drum_n: [f64; 2],
    tension_cabin_n: [f64; 2],
    commanded_torque_nm: f64,
    drive_demand_nm: f64,
    drive_torque_nm: f64,
    brake_torque_nm: f64,
    elongation_m: [f64; 2],
}

/// The console's shared state.
#[derive(Debug)]
pub struct State {
    cell: Arc<SnapshotCell>,
    counters: SharedCounters,
    info: String,
    injector: Option<Injector>,
    trip: Option<Arc<TripControl>>,
    token: String,
    latest: tokio::sync::watch::Sender<Arc<str>>,
    /// The run ended: its verdict, for every open page (then the streams end).
    ended: tokio::sync::watch::Sender<Option<Arc<str>>>,
    history: Mutex<History>,
    streams: AtomicUsize,
    allowed: Allowed,
}

#[derive(Debug, Default)]
struct History {
    rows: VecDeque<HistoryRow>,
    dropped: u64,
}

impl State {
    /// From the sources, the token and the names the console answers under.
    pub fn new(src: ConsoleSources, token: String, allowed: Allowed) -> Arc<Self> {
        let mut info: Info = src.info;
        info.controls = src.injector.is_some();
        info.trip_control = src.trip.is_some();
        let info = serde_json::to_string(&info).unwrap_or_else(|_| "{}".into());
        let (latest, _) = tokio::sync::watch::channel(Arc::<str>::from("{}"));
        Arc::new(Self {
            cell: src.cell,
            counters: src.counters,
            info,
            injector: src.injector,
            trip: src.trip,
            token,
            latest,
            history: Mutex::new(History::default()),
            streams: AtomicUsize::new(0),
            ended: tokio::sync::watch::channel(None).0,
            allowed,
        })
    }

    /// The run ended with this verdict (JSON): every page shows it and keeps the final view.
    pub(crate) fn end(&self, verdict_json: &str) {
        self.ended.send_replace(Some(Arc::from(verdict_json)));
    }

    /// Live streams open now.
    pub(crate) fn open_streams(&self) -> usize {
        self.streams.load(Ordering::Acquire)
    }

    fn authorised(&self, h: &HeaderMap) -> bool {
        let given = h
            .get("x-hoistsim-token")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        // Constant time in the token's length.
        let (a, b) = (given.as_bytes(), self.token.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

/// The live view as the page reads it: every [`LiveView`] field under its own name (NaN
/// becomes `null`), and what the console adds.
#[derive(Serialize)]
struct Live<'a> {
    #[serde(flatten)]
    view: &'a LiveView,
    /// Ticks that overran their period so far.
    overruns: u64,
    /// The scenario's trip: "waiting" for Start, "running", "stopping" (None: no trip
    /// control here).
    trip: Option<&'static str>,
}

fn live_json(v: &LiveView, c: &Counters, trip: Option<&TripControl>) -> String {
    let j = Live {
        view: v,
        overruns: Counters::get(&c.overruns),
        trip: trip.map(|t| match t.get() {
            TripRequest::Hold => "waiting",
            TripRequest::Run => "running",
            TripRequest::Stop => "stopping",
        }),
    };
    serde_json::to_string(&j).unwrap_or_else(|_| "{}".into())
}

/// Sample the live view at [`SAMPLE_HZ`]: the latest JSON for the streams, and a history
/// row at [`HISTORY_HZ`].
async fn sample(st: Arc<State>) {
    let mut every = tokio::time::interval(Duration::from_millis(1000 / SAMPLE_HZ));
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut n = 0u64;
    let mut last_tick = u64::MAX;
    loop {
        every.tick().await;
        let Some(v) = st.cell.read() else { continue };
        if st.cell.published() == 0 {
            continue;
        }
        st.latest
            .send_replace(Arc::from(live_json(&v, &st.counters, st.trip.as_deref())));
        n += 1;
        if n.is_multiple_of(SAMPLE_HZ / HISTORY_HZ) && v.tick != last_tick {
            last_tick = v.tick;
            let row = HistoryRow::from(&v);
            if let Ok(mut h) = st.history.lock() {
                if h.rows.len() as u64 >= HISTORY_S * HISTORY_HZ {
                    h.rows.pop_front();
                    h.dropped += 1;
                }
                h.rows.push_back(row);
            }
        }
    }
}

/// The routes, behind the request guard ([`guard`]): what [`serve`] answers (and what the
/// HTTP fuzz target drives).
pub fn router(st: Arc<State>) -> Router {
    Router::new()
        .route("/", get(page))
        .route(
            "/app.js",
            get(|| async { asset(assets::APP_JS, "text/javascript") }),
        )
        .route(
            "/app.css",
            get(|| async { asset(assets::APP_CSS, "text/css") }),
        )
        .route("/api/info", get(info))
        .route("/api/live", get(live))
        .route("/api/stream", get(stream))
        .route("/api/history", get(history))
        .route("/api/action", post(action))
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .layer(axum::middleware::from_fn_with_state(st.clone(), screen))
        .with_state(st)
}

/// Every request: Host and Origin checked first ([`guard`]); every response: the security
/// headers.
async fn screen(AxState(st): AxState<Arc<State>>, req: Request, next: Next) -> Response {
    let mut r = match st.allowed.screen(req.method(), req.headers()) {
        Ok(()) => next.run(req).await,
        Err(refusal) => {
            tracing::warn!(refusal = refusal.message(), "console: request refused");
            (StatusCode::FORBIDDEN, refusal.message()).into_response()
        }
    };
    guard::secure(r.headers_mut());
    r
}

/// Serve until `shutdown` fires (connections bounded as the console's `conn` module says:
/// count, header and idle time, stream writes).
pub(crate) async fn serve(
    listener: std::net::TcpListener,
    st: Arc<State>,
    shutdown: tokio::sync::oneshot::Receiver<()>,
) {
    let listener = match tokio::net::TcpListener::from_std(listener) {
        Ok(l) => l,
        Err(e) => {
            tracing::error!(error = %e, "console: cannot serve");
            return;
        }
    };
    let sampler = tokio::spawn(sample(st.clone()));
    let table = super::conn::Table::new(super::conn::MAX_CONNECTIONS, super::conn::IDLE_TIMEOUT);
    // Not a graceful shutdown: open live streams never end by themselves, and the run must
    // not wait for a browser tab. Leaving here drops the runtime and every connection.
    super::conn::accept_loop(listener, router(st), table, async {
        let _ = shutdown.await;
    })
    .await;
    sampler.abort();
}

fn asset(body: &'static str, ty: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, ty),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

async fn page() -> Response {
    asset(assets::INDEX_HTML, "text/html; charset=utf-8")
}

fn json_text(s: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], s).into_response()
}

async fn info(AxState(st): AxState<Arc<State>>) -> Response {
    json_text(st.info.clone())
}

async fn live(AxState(st): AxState<Arc<State>>) -> Response {
    json_text(st.latest.borrow().to_string())
}

async fn history(AxState(st): AxState<Arc<State>>) -> Response {
    #[derive(Serialize)]
    struct H {
        rows: Vec<HistoryRow>,
        dropped: u64,
    }
    let (rows, dropped) = match st.history.lock() {
        Ok(h) => (h.rows.iter().copied().collect(), h.dropped),
        Err(_) => (Vec::new(), 0),
    };
    json_text(serde_json::to_string(&H { rows, dropped }).unwrap_or_else(|_| "{}".into()))
}

/// Counts an open stream; frees its slot when dropped.
struct StreamSlot(Arc<State>);

impl Drop for StreamSlot {
    fn drop(&mut self) {
        self.0.streams.fetch_sub(1, Ordering::AcqRel);
    }
}

async fn stream(AxState(st): AxState<Arc<State>>, headers: HeaderMap) -> Response {
    // The last slot is kept for a page with the token: streams of view-only pages (or of
    // anyone on the host) cannot take the operator's view away.
    let limit = if st.authorised(&headers) {
        MAX_STREAMS
    } else {
        MAX_STREAMS - 1
    };
    if st.streams.fetch_add(1, Ordering::AcqRel) >= limit {
        st.streams.fetch_sub(1, Ordering::AcqRel);
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            format!("{MAX_STREAMS} live streams are open; close one or use /api/live"),
        )
            .into_response();
    }
    let slot = StreamSlot(st.clone());
    let rx = st.latest.subscribe();
    let end = st.ended.subscribe();
    // Each live view as it comes; once the run has ended, the verdict (`event: end`) and the
    // end of the stream.
    let s = futures_util::stream::unfold(
        (rx, end, slot, false),
        |(mut rx, mut end, slot, done)| async move {
            if done {
                return None;
            }
            let ended = end.borrow_and_update().clone();
            if let Some(v) = ended {
                let e = Event::default().event("end").data(&*v);
                return Some((Ok::<_, std::convert::Infallible>(e), (rx, end, slot, true)));
            }
            tokio::select! {
                r = rx.changed() => {
                    r.ok()?;
                    let data = rx.borrow_and_update().to_string();
                    Some((Ok(Event::default().data(data)), (rx, end, slot, false)))
                }
                r = end.changed() => {
                    r.ok()?;
                    let v = end.borrow_and_update().clone().unwrap_or_default();
                    let e = Event::default().event("end").data(&*v);
                    Some((Ok(e), (rx, end, slot, true)))
                }
            }
        },
    );
    Sse::new(s)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(5)))
        .into_response()
}

/// An operator action.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ActionRequest {
    /// `estop`, `inject`, `undo`, `claim`, `trip-start` or `trip-stop`.
    pub(crate) op: String,
    /// For `inject`: the keys of a scenario event row without a trigger, as `hoistsim
    /// inject` takes them (`kind = "encoder-drift", counts_per_s = 500, duration_s = 2`).
    #[serde(default)]
    pub(crate) line: Option<String>,
    /// For `undo`: the fault kind to end (its parameters are the loop's own).
    #[serde(default)]
    pub(crate) kind: Option<String>,
    /// For `claim`: the client number to hand command authority to.
    #[serde(default)]
    pub(crate) client: Option<u16>,
}

#[derive(Serialize)]
struct ActionAnswer {
    ok: bool,
    message: String,
}

fn answer(code: StatusCode, ok: bool, message: impl Into<String>) -> Response {
    (
        code,
        Json(ActionAnswer {
            ok,
            message: message.into(),
        }),
    )
        .into_response()
}

/// The request for the loop that an action stands for (validated as the inject socket
/// validates its lines).
fn loop_request(
    req: &ActionRequest,
    cfg: &crate::config::Config,
) -> Result<crate::rt::action::Request, String> {
    use crate::scenario::live::{parse_request, Parsed};
    let line = match req.op.as_str() {
        "estop" => "kind = \"emergency-stop\"".to_string(),
        "inject" => match &req.line {
            Some(l) if l.len() <= 1024 => l.clone(),
            Some(_) => return Err("`line` longer than 1024 bytes".into()),
            None => return Err("`line` is missing: the fault's keys, e.g. kind = \"encoder-freeze\", duration_s = 2".into()),
        },
        "undo" => match &req.kind {
            Some(k) if k.len() <= 64 => format!("undo = {}", toml::Value::String(k.clone())),
            _ => return Err("`kind` is missing: the fault kind to undo, e.g. brake-fade".into()),
        },
        "claim" => match req.client {
            Some(c) => format!("claim = {c}"),
            None => return Err("`client` is missing: the client number to hand command authority to".into()),
        },
        other => {
            return Err(format!(
                "unknown op {:?}: estop, inject, undo, claim, trip-start, trip-stop",
                other.chars().take(40).collect::<String>()
            ))
        }
    };
    match parse_request(&line, cfg)? {
        Parsed::Loop(r) => Ok(r),
        Parsed::Info => Err("`info` is not an action".into()),
    }
}

async fn action(
    AxState(st): AxState<Arc<State>>,
    peer: Option<axum::Extension<super::conn::Peer>>,
    headers: HeaderMap,
    body: Result<Json<ActionRequest>, axum::extract::rejection::JsonRejection>,
) -> Response {
    if !st.authorised(&headers) {
        return answer(
            StatusCode::FORBIDDEN,
            false,
            "view only: controls need the token printed when the console started (open the URL it printed)",
        );
    }
    let Json(req) = match body {
        Ok(b) => b,
        // 413 for a body over the limit, 400/415/422 for the rest, as axum classifies them.
        Err(e) => return answer(e.status(), false, e.body_text()),
    };
    if req.op == "trip-start" || req.op == "trip-stop" {
        let Some(t) = &st.trip else {
            return answer(
                StatusCode::CONFLICT,
                false,
                "no trip to start or stop here: the console controls the reference controller's trip in `scenario` only",
            );
        };
        let start = req.op == "trip-start";
        t.set(if start {
            TripRequest::Run
        } else {
            TripRequest::Stop
        });
        tracing::warn!(op = %req.op, "console: operator");
        return answer(
            StatusCode::OK,
            true,
            if start { "trip started" } else { "stopping" },
        );
    }
    let Some(inj) = st.injector.clone() else {
        return answer(
            StatusCode::CONFLICT,
            false,
            "this run takes no operator actions",
        );
    };
    let request = match loop_request(&req, inj.config()) {
        Ok(r) => r,
        Err(e) => return answer(StatusCode::BAD_REQUEST, false, e),
    };
    let seq = match inj.queue(request, Origin::Console) {
        Ok(s) => s,
        Err(e) => return answer(StatusCode::SERVICE_UNAVAILABLE, false, e),
    };
    let t0 = tokio::time::Instant::now();
    loop {
        if let Some(o) = inj.ack(seq) {
            let a = crate::scenario::live::answer_of(request, o);
            if a.ok {
                let from = peer.map(|p| p.0 .0.to_string()).unwrap_or_default();
                tracing::warn!(op = %req.op, request = request.name(), %from, "console: operator action applied");
            }
            let code = if a.ok {
                StatusCode::OK
            } else {
                StatusCode::CONFLICT
            };
            return answer(code, a.ok, a.message);
        }
        if t0.elapsed() > crate::scenario::live::APPLY_TIMEOUT {
            return answer(
                StatusCode::GATEWAY_TIMEOUT,
                false,
                crate::scenario::live::timeout_message(),
            );
        }
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
}
