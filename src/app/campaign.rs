//! Campaigns: the cases of scenario files or of a campaign file (a sweep), the share one
//! runner takes (`--shard`), retries of inconclusive cases, and what a CI system keeps: a
//! summary JSON, JUnit XML, an HTML pass/fail matrix and every case's report. `hoistsim
//! campaign merge` joins the shards' outputs into one and says which cases are missing or
//! duplicated.
//!
//! Outcomes and exit codes (README "Campaigns"): every case PASS: 0; any case FAILED, could
//! not run (ERROR), missing or duplicated with different results: 1; otherwise any
//! INCONCLUSIVE (its timing invalid after every retry): 4; a signal: 130.

use super::scenario::{scenario, ScenarioOptions};
use super::{Ended, Error, Result};
use crate::scenario::junit;
use crate::scenario::report::ScenarioReport;
use crate::scenario::shard::{fnv1a64, Shard};
use crate::scenario::sweep::{self, Case};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The summary's format tag.
const FORMAT: &str = "hoistsim-campaign/1";
/// The largest summary `merge` reads, bytes.
const MAX_SUMMARY_BYTES: u64 = 256 << 20;
/// The most retries of one case.
pub(crate) const MAX_RETRIES: u32 = 20;

/// One attempt at a case.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct Attempt {
    /// `PASS`, `FAILED`, `INCONCLUSIVE`, `INTERRUPTED` or `ERROR` (could not run).
    pub(crate) outcome: String,
    /// Wall time, s.
    pub(crate) wall_s: f64,
    /// Reasons against the verdict.
    #[serde(default)]
    pub(crate) reasons: Vec<String>,
    /// Why its timing was invalid.
    #[serde(default)]
    pub(crate) timing: Vec<String>,
    /// Why it could not run.
    #[serde(default)]
    pub(crate) error: Option<String>,
}

/// One case's result: its last attempt decides.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct CaseRecord {
    /// Case id.
    pub(crate) id: String,
    /// Scenario file.
    pub(crate) file: String,
    /// The last attempt's outcome.
    pub(crate) outcome: String,
    /// Every attempt, in order.
    pub(crate) attempts: Vec<Attempt>,
    /// The last attempt's report (None: it could not run).
    pub(crate) report: Option<ScenarioReport>,
}

/// Case counts by outcome.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub(crate) struct Counts {
    /// PASS.
    pub(crate) pass: usize,
    /// FAILED.
    pub(crate) failed: usize,
    /// INCONCLUSIVE after every retry.
    pub(crate) inconclusive: usize,
    /// Could not run.
    pub(crate) error: usize,
    /// INTERRUPTED, or not run after a signal.
    pub(crate) interrupted: usize,
    /// In the campaign but in no shard's output (merge).
    pub(crate) missing: usize,
    /// In more than one shard's output with different results (merge).
    pub(crate) duplicated: usize,
}

/// A campaign's (or one shard's) results.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Summary {
    /// [`FORMAT`].
    pub(crate) format: String,
    /// Campaign name.
    pub(crate) campaign: String,
    /// FNV-1a of every case id of the whole campaign (shards of one campaign agree).
    pub(crate) digest: String,
    /// Every case id of the whole campaign, in expansion order.
    pub(crate) case_ids: Vec<String>,
    /// This runner's share (None: all, or merged).
    pub(crate) shard: Option<Shard>,
    /// The shards merged (merge only).
    #[serde(default)]
    pub(crate) merged_from: Vec<String>,
    /// Wall time, s.
    pub(crate) wall_s: f64,
    /// Counts.
    pub(crate) counts: Counts,
    /// Ids missing from every shard (merge).
    #[serde(default)]
    pub(crate) missing: Vec<String>,
    /// Ids in more than one shard (merge; the first shard's result is kept).
    #[serde(default)]
    pub(crate) duplicated: Vec<String>,
    /// The cases run, in campaign order.
    pub(crate) cases: Vec<CaseRecord>,
}

/// The digest of a campaign's case list.
fn digest(ids: &[String]) -> String {
    format!("{:016x}", fnv1a64(ids.join("\n").as_bytes()))
}

/// A case's directory name: readable and safe (no separators, no dots alone), unique by a
/// hash of the id.
pub(crate) fn slug(id: &str) -> String {
    let mut s: String = id
        .chars()
        .map(|c| match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '.' | '_' | '=' | '-' => c,
            '/' => '~',
            _ => '_',
        })
        .take(100)
        .collect();
    s = s.trim_start_matches('.').to_string();
    format!("{s}-{:08x}", fnv1a64(id.as_bytes()) as u32)
}

/// What running a campaign needs besides its cases.
pub(crate) struct RunSpec {
    /// Real time over socketcand (cases one after another), else virtual time in parallel.
    pub(crate) realtime: bool,
    /// socketcand port (real time).
    pub(crate) port: u16,
    /// The codec (real time).
    pub(crate) profile: Option<crate::config::Profile>,
    /// Re-runs of a case whose timing was invalid.
    pub(crate) retries: u32,
    /// Signals (real time).
    pub(crate) signals: super::run::Signals,
}

fn attempt_of(r: &Result<super::scenario::ScenarioOutcome>, wall_s: f64) -> Attempt {
    match r {
        Ok(o) => Attempt {
            outcome: o.verdict.outcome().name().into(),
            wall_s,
            reasons: o.verdict.reasons.clone(),
            timing: o.verdict.timing.clone(),
            error: None,
        },
        Err(e) => Attempt {
            outcome: "ERROR".into(),
            wall_s,
            reasons: Vec::new(),
            timing: Vec::new(),
            error: Some(super::error_chain(e)),
        },
    }
}

/// Run one case, again while its timing is invalid and retries are left.
fn run_case(c: &Case, spec: &RunSpec) -> CaseRecord {
    let mut attempts = Vec::new();
    let report = loop {
        let t0 = std::time::Instant::now();
        let r = scenario(&ScenarioOptions {
            file: c.file.clone(),
            text: c.text.clone(),
            config: c.config.clone(),
            realtime: spec.realtime,
            port: spec.port,
            profile: spec.profile,
            record: None,
            force: false,
            signals: spec.signals.clone(),
            console: None,
        });
        let a = attempt_of(&r, t0.elapsed().as_secs_f64());
        let again = a.outcome == "INCONCLUSIVE" && (attempts.len() as u32) < spec.retries;
        if a.outcome == "INCONCLUSIVE" {
            tracing::warn!(case = %c.id, attempt = attempts.len() + 1, retry = again, "case INCONCLUSIVE: {}", a.timing.join("; "));
        }
        attempts.push(a);
        if !again {
            break r.ok().map(|o| o.report);
        }
    };
    CaseRecord {
        id: c.id.clone(),
        file: c.file.display().to_string(),
        outcome: attempts
            .last()
            .map(|a| a.outcome.clone())
            .unwrap_or_default(),
        attempts,
        report,
    }
}

/// Run `cases` (the runner's share of `all`) and summarise.
pub(crate) fn run(
    name: &str,
    all: &[Case],
    cases: &[Case],
    shard: Option<Shard>,
    spec: &RunSpec,
) -> Summary {
    let t0 = std::time::Instant::now();
    let records: Vec<CaseRecord> = if spec.realtime {
        let mut v = Vec::new();
        for c in cases {
            if spec.signals.received().is_some() {
                break;
            }
            v.push(run_case(c, spec));
        }
        v
    } else {
        let r = crate::sim::parallel::map_ordered(cases, |c| run_case(c, spec), |_, _| {});
        cases
            .iter()
            .zip(r)
            .map(|(c, r)| {
                r.unwrap_or_else(|| CaseRecord {
                    id: c.id.clone(),
                    file: c.file.display().to_string(),
                    outcome: "ERROR".into(),
                    attempts: vec![Attempt {
                        outcome: "ERROR".into(),
                        wall_s: 0.0,
                        reasons: Vec::new(),
                        timing: Vec::new(),
                        error: Some("a campaign worker panicked".into()),
                    }],
                    report: None,
                })
            })
            .collect()
    };
    let ids: Vec<String> = all.iter().map(|c| c.id.clone()).collect();
    let mut s = Summary {
        format: FORMAT.into(),
        campaign: name.into(),
        digest: digest(&ids),
        case_ids: ids,
        shard,
        merged_from: Vec::new(),
        wall_s: t0.elapsed().as_secs_f64(),
        counts: Counts::default(),
        missing: Vec::new(),
        duplicated: Vec::new(),
        cases: records,
    };
    // Cases a signal kept from running count as interrupted.
    s.counts = count(&s.cases);
    s.counts.interrupted += cases.len() - s.cases.len();
    s
}

fn count(cases: &[CaseRecord]) -> Counts {
    let mut n = Counts::default();
    for c in cases {
        match c.outcome.as_str() {
            "PASS" => n.pass += 1,
            "FAILED" => n.failed += 1,
            "INCONCLUSIVE" => n.inconclusive += 1,
            "INTERRUPTED" => n.interrupted += 1,
            _ => n.error += 1,
        }
    }
    n
}

impl Summary {
    /// How the command ends (module doc).
    pub(crate) fn ended(&self) -> Ended {
        let n = &self.counts;
        if n.interrupted > 0 {
            Ended::Interrupted
        } else if n.failed + n.error + n.missing + n.duplicated > 0 {
            Ended::Failed
        } else if n.inconclusive > 0 {
            Ended::Inconclusive
        } else {
            Ended::Pass
        }
    }

    /// One line per case and the totals.
    pub(crate) fn text(&self) -> String {
        let mut s = String::new();
        for c in &self.cases {
            let tries = if c.attempts.len() > 1 {
                format!(
                    " after {} attempts ({})",
                    c.attempts.len(),
                    c.attempts
                        .iter()
                        .map(|a| a.outcome.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            } else {
                String::new()
            };
            s += &format!("  {:<12} {}{tries}\n", c.outcome, c.id);
            let last = c.attempts.last();
            if let Some(e) = last.and_then(|a| a.error.as_ref()) {
                s += &format!("               could not run: {e}\n");
            }
            if c.outcome != "PASS" {
                for r in last.iter().flat_map(|a| a.timing.iter().chain(&a.reasons)) {
                    s += &format!("               {r}\n");
                }
            }
        }
        for m in &self.missing {
            s += &format!("  {:<12} {m} (in no shard's output)\n", "MISSING");
        }
        for d in &self.duplicated {
            s += &format!(
                "  {:<12} {d} (in more than one shard's output)\n",
                "DUPLICATED"
            );
        }
        let n = &self.counts;
        let shard = self
            .shard
            .as_ref()
            .map(|s| {
                format!(
                    " (shard {}/{} of {} cases, from {})",
                    s.k,
                    s.n,
                    self.case_ids.len(),
                    s.source
                )
            })
            .unwrap_or_default();
        s += &format!(
            "campaign: {:?}: {} case(s){shard}: {} passed, {} failed, {} inconclusive, {} could not run{}{}{} in {:.1} s\n",
            self.campaign,
            self.cases.len(),
            n.pass,
            n.failed,
            n.inconclusive,
            n.error,
            if n.interrupted > 0 { format!(", {} interrupted", n.interrupted) } else { String::new() },
            if n.missing > 0 { format!(", {} missing", n.missing) } else { String::new() },
            if n.duplicated > 0 { format!(", {} duplicated", n.duplicated) } else { String::new() },
            self.wall_s
        );
        s
    }

    /// JUnit XML (missing cases are errors).
    pub(crate) fn junit(&self) -> String {
        let missing_msg = "in the campaign but in no shard's output";
        let mut suites: Vec<junit::Suite<'_>> = self
            .cases
            .iter()
            .map(|c| {
                let last = c.attempts.last();
                let ran = match (&c.report, last) {
                    (Some(r), Some(a)) => junit::Ran::Report {
                        report: r,
                        reasons: &a.reasons,
                        timing: &a.timing,
                    },
                    (_, a) => junit::Ran::Error {
                        kind: "could-not-run",
                        message: a
                            .and_then(|a| a.error.as_deref())
                            .unwrap_or("could not run"),
                    },
                };
                junit::Suite {
                    id: &c.id,
                    file: &c.file,
                    time_s: last.map_or(0.0, |a| a.wall_s),
                    attempts: c.attempts.len(),
                    outcome: &c.outcome,
                    ran,
                }
            })
            .collect();
        for m in &self.missing {
            suites.push(junit::Suite {
                id: m,
                file: "",
                time_s: 0.0,
                attempts: 0,
                outcome: "MISSING",
                ran: junit::Ran::Error {
                    kind: "missing",
                    message: missing_msg,
                },
            });
        }
        junit::xml(&self.campaign, &suites)
    }

    /// Write `summary.json`, `junit.xml`, `index.html` and each case's report under `dir`.
    pub(crate) fn write(&self, dir: &Path) -> Result<()> {
        let dir = super::out_dir(dir)?;
        for c in &self.cases {
            let d = dir.join("cases").join(slug(&c.id));
            std::fs::create_dir_all(&d).map_err(Error::io(format!("creating {}", d.display())))?;
            let mut text = String::new();
            for (i, a) in c.attempts.iter().enumerate() {
                text += &format!("attempt {}: {} ({:.1} s)\n", i + 1, a.outcome, a.wall_s);
                for r in a.timing.iter().chain(&a.reasons).chain(&a.error) {
                    text += &format!("  {r}\n");
                }
            }
            if let Some(r) = &c.report {
                text += &r.text();
                super::write_file(
                    &d.join("report.json"),
                    &serde_json::to_string_pretty(r).expect("a report serialises"),
                )?;
            }
            super::write_file(&d.join("report.txt"), &text)?;
        }
        super::write_file(
            &dir.join("summary.json"),
            &serde_json::to_string_pretty(self).expect("a summary serialises"),
        )?;
        super::write_file(&dir.join("junit.xml"), &self.junit())?;
        super::write_file(&dir.join("index.html"), &super::campaign_html::page(self))?;
        Ok(())
    }
}

/// Read one shard's `summary.json`.
fn read_summary(dir: &Path) -> Result<Summary> {
    use std::io::Read;
    let p = dir.join("summary.json");
    let f = std::fs::File::open(&p).map_err(Error::io(format!("opening {}", p.display())))?;
    let mut text = String::new();
    f.take(MAX_SUMMARY_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(Error::io(format!("reading {}", p.display())))?;
    let bad = |m: String| Error::Usage(format!("{}: {m}", p.display()));
    if text.len() as u64 > MAX_SUMMARY_BYTES {
        return Err(bad(format!("larger than {MAX_SUMMARY_BYTES} bytes")));
    }
    let s: Summary = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    if s.format != FORMAT {
        return Err(bad(format!("format {:?}, expected {FORMAT:?}", s.format)));
    }
    if s.case_ids.len() > sweep::MAX_CASES || s.cases.len() > sweep::MAX_CASES {
        return Err(bad(format!("more than {} cases", sweep::MAX_CASES)));
    }
    if digest(&s.case_ids) != s.digest {
        return Err(bad("its case list does not match its digest".into()));
    }
    Ok(s)
}

/// Join shard summaries of one campaign.
pub(crate) fn merge(dirs: &[PathBuf]) -> Result<Summary> {
    let shards: Vec<Summary> = dirs
        .iter()
        .map(|d| read_summary(d))
        .collect::<Result<_>>()?;
    let first = shards
        .first()
        .ok_or_else(|| Error::Usage("merge needs at least one shard directory".into()))?;
    for (d, s) in dirs.iter().zip(&shards) {
        if s.digest != first.digest {
            return Err(Error::Usage(format!(
                "{}: campaign {:?} (digest {}) is not {:?} (digest {}) of {}: shards of different campaigns",
                d.display(),
                s.campaign,
                s.digest,
                first.campaign,
                first.digest,
                dirs[0].display()
            )));
        }
    }
    let mut by_id: std::collections::HashMap<&str, &CaseRecord> = Default::default();
    let mut duplicated = Vec::new();
    let mut conflicting = 0;
    for s in &shards {
        for c in &s.cases {
            if let Some(prev) = by_id.get(c.id.as_str()) {
                // The same case twice with the same result is reported; with different
                // results it fails the campaign (which one is true?).
                if !duplicated.contains(&c.id) {
                    duplicated.push(c.id.clone());
                }
                if serde_json::to_string(*prev).ok() != serde_json::to_string(c).ok() {
                    conflicting += 1;
                    tracing::warn!(case = %c.id, "case in two shards with different results");
                }
                continue;
            }
            by_id.insert(&c.id, c);
        }
    }
    let mut cases = Vec::new();
    let mut missing = Vec::new();
    for id in &first.case_ids {
        match by_id.get(id.as_str()) {
            Some(c) => cases.push((*c).clone()),
            None => missing.push(id.clone()),
        }
    }
    let mut counts = count(&cases);
    counts.missing = missing.len();
    counts.duplicated = conflicting;
    let shard_text = |s: &Summary, d: &Path| match &s.shard {
        Some(sh) => format!("{} (shard {}/{})", d.display(), sh.k, sh.n),
        None => d.display().to_string(),
    };
    Ok(Summary {
        format: FORMAT.into(),
        campaign: first.campaign.clone(),
        digest: first.digest.clone(),
        case_ids: first.case_ids.clone(),
        shard: None,
        merged_from: shards
            .iter()
            .zip(dirs)
            .map(|(s, d)| shard_text(s, d))
            .collect(),
        wall_s: shards.iter().map(|s| s.wall_s).fold(0.0, f64::max),
        counts,
        missing,
        duplicated,
        cases,
    })
}

/// `hoistsim campaign ...`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    cmd: Sub,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    /// Join shard outputs (`scenario CAMPAIGN --shard K/N --out DIR`) into one summary.json,
    /// junit.xml and index.html; say which cases are missing or duplicated.
    Merge(MergeArgs),
}

/// `hoistsim campaign merge --out DIR SHARD_DIR...`.
#[derive(Debug, clap::Args)]
struct MergeArgs {
    /// The shards' output directories.
    #[arg(required = true, num_args = 1..)]
    dirs: Vec<PathBuf>,
    /// Where the merged outputs go (created if missing).
    #[arg(long)]
    out: PathBuf,
}

/// Merge and print; the exit code is the merged campaign's.
pub fn exec(a: Args) -> Result<Ended> {
    let Sub::Merge(m) = a.cmd;
    let s = merge(&m.dirs)?;
    s.write(&m.out)?;
    print!("{}", s.text());
    for d in &s.merged_from {
        println!("  merged: {d}");
    }
    println!(
        "wrote {}/summary.json, junit.xml, index.html",
        m.out.display()
    );
    let e = s.ended();
    println!(
        "verdict: {}",
        match e {
            Ended::Pass => "PASS",
            Ended::Failed => "FAILED",
            Ended::Inconclusive => "INCONCLUSIVE",
            Ended::Interrupted => "INTERRUPTED",
        }
    );
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_safe_and_distinct() {
        let a = slug("up/A/actuators.brake_mode=two-stage");
        assert!(a.starts_with("up~A~actuators.brake_mode=two-stage-"), "{a}");
        assert!(!slug("../../etc").contains('/'));
        assert!(!slug("..").starts_with('.'));
        assert_ne!(slug("a/b"), slug("a~b"));
    }
}
