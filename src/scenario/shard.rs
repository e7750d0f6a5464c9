//! Shards: a stable share of a campaign for one of N runners. A case belongs to shard
//! `fnv1a64(id) mod N + 1`, so adding a case moves no other case, and every runner decides
//! alone (no scheduler, no coordination). `auto` takes the index and the count from the CI
//! system's or the cluster's own variables.

/// One runner's share: shard `k` of `n` (1-based), and where that was read from.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Shard {
    /// This shard, 1..=n.
    pub(crate) k: u32,
    /// The number of shards.
    pub(crate) n: u32,
    /// `--shard K/N`, or the variables `auto` read.
    pub(crate) source: String,
}

/// The most shards.
pub(crate) const MAX_SHARDS: u32 = 10_000;

/// FNV-1a, 64 bit: fixed by its definition, the same on every machine and release.
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl Shard {
    /// Whether case `id` belongs to this shard.
    pub(crate) fn holds(&self, id: &str) -> bool {
        of(id, self.n) == self.k
    }
}

/// The shard (1..=n) case `id` belongs to.
pub(crate) fn of(id: &str, n: u32) -> u32 {
    (fnv1a64(id.as_bytes()) % u64::from(n.max(1))) as u32 + 1
}

fn k_of_n(k: u64, n: u64, source: String) -> Result<Shard, String> {
    if n == 0 || n > u64::from(MAX_SHARDS) {
        return Err(format!("{source}: the shard count must be 1-{MAX_SHARDS}"));
    }
    if k == 0 || k > n {
        return Err(format!("{source}: shard {k} of {n} does not exist (1-{n})"));
    }
    Ok(Shard {
        k: k as u32,
        n: n as u32,
        source,
    })
}

fn num(env: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<u64>, String> {
    match env(name) {
        None => Ok(None),
        Some(v) => v
            .trim()
            .parse::<u64>()
            .map(Some)
            .map_err(|_| format!("{name}={v:?} is not a whole number")),
    }
}

/// Parse `--shard`: `K/N` (1-based), or `auto` from the environment `env`:
/// * GitLab CI `parallel:` — `CI_NODE_INDEX` (1-based), `CI_NODE_TOTAL`;
/// * Kubernetes Indexed Job — `JOB_COMPLETION_INDEX` (0-based) and `JOB_COMPLETIONS` (the
///   Job's `completions`, which Kubernetes does not export: the pod template sets it);
/// * Slurm job array — `SLURM_ARRAY_TASK_ID` less `SLURM_ARRAY_TASK_MIN`, `SLURM_ARRAY_TASK_COUNT`
///   (a step other than 1 is refused);
/// * GitHub Actions has no such variables: its matrix passes `--shard ${{ matrix.shard }}/N`.
///
/// None found, or more than one system's, is an error: a runner that guessed would run the
/// whole campaign or someone else's share.
pub(crate) fn parse(s: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<Shard, String> {
    if s != "auto" {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard {s:?}: give K/N (e.g. 2/4) or auto"))?;
        let p = |x: &str| {
            x.trim()
                .parse::<u64>()
                .map_err(|_| format!("--shard {s:?}: {x:?} is not a whole number"))
        };
        return k_of_n(p(k)?, p(n)?, format!("--shard {s}"));
    }
    let mut found = Vec::new();
    if let (Some(i), Some(n)) = (num(env, "CI_NODE_INDEX")?, num(env, "CI_NODE_TOTAL")?) {
        found.push(k_of_n(
            i,
            n,
            format!("GitLab CI_NODE_INDEX={i} CI_NODE_TOTAL={n}"),
        ));
    }
    if let Some(i) = num(env, "JOB_COMPLETION_INDEX")? {
        let src = format!("Kubernetes JOB_COMPLETION_INDEX={i}");
        found.push(match num(env, "JOB_COMPLETIONS")? {
            Some(n) => k_of_n(i + 1, n, format!("{src} JOB_COMPLETIONS={n}")),
            None => Err(format!(
                "{src} without JOB_COMPLETIONS: set it in the pod template to the Job's `completions`"
            )),
        });
    }
    if let Some(id) = num(env, "SLURM_ARRAY_TASK_ID")? {
        let min = num(env, "SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let src = format!("Slurm SLURM_ARRAY_TASK_ID={id} SLURM_ARRAY_TASK_MIN={min}");
        found.push(match (num(env, "SLURM_ARRAY_TASK_COUNT")?, num(env, "SLURM_ARRAY_TASK_STEP")?) {
            (_, Some(step)) if step != 1 => Err(format!(
                "{src}: SLURM_ARRAY_TASK_STEP={step}; shards need a contiguous array (--array=0-N with step 1)"
            )),
            (Some(n), _) if id >= min => {
                k_of_n(id - min + 1, n, format!("{src} SLURM_ARRAY_TASK_COUNT={n}"))
            }
            (Some(_), _) => Err(format!("{src}: the task id is below the array's first")),
            (None, _) => Err(format!("{src} without SLURM_ARRAY_TASK_COUNT")),
        });
    }
    match found.len() {
        1 => found.pop().expect("one"),
        0 if env("GITHUB_ACTIONS").as_deref() == Some("true") => Err(
            "--shard auto: GitHub Actions exports no shard index; pass it from the matrix: --shard ${{ matrix.shard }}/N".into(),
        ),
        0 => Err("--shard auto: no CI shard variables found (GitLab CI_NODE_INDEX/CI_NODE_TOTAL, Kubernetes JOB_COMPLETION_INDEX/JOB_COMPLETIONS, Slurm SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT); give --shard K/N".into()),
        _ => Err(format!(
            "--shard auto: more than one system's shard variables are set ({}); give --shard K/N",
            found
                .iter()
                .map(|r| match r {
                    Ok(s) => s.source.clone(),
                    Err(e) => e.clone(),
                })
                .collect::<Vec<_>>()
                .join("; ")
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &'static [(&'static str, &'static str)]) -> impl Fn(&str) -> Option<String> {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn each_systems_variables_give_its_shard() {
        let p = |vars| parse("auto", &env(vars)).map(|s| (s.k, s.n));
        assert_eq!(
            p(&[("CI_NODE_INDEX", "3"), ("CI_NODE_TOTAL", "4")]),
            Ok((3, 4))
        );
        assert_eq!(
            p(&[("JOB_COMPLETION_INDEX", "0"), ("JOB_COMPLETIONS", "4")]),
            Ok((1, 4))
        );
        assert_eq!(
            p(&[
                ("SLURM_ARRAY_TASK_ID", "7"),
                ("SLURM_ARRAY_TASK_MIN", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "4")
            ]),
            Ok((4, 4))
        );
        assert!(p(&[("JOB_COMPLETION_INDEX", "0")]).is_err());
        assert!(p(&[("CI_NODE_INDEX", "5"), ("CI_NODE_TOTAL", "4")]).is_err());
        assert!(p(&[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_STEP", "2")
        ])
        .is_err());
        let gh = p(&[("GITHUB_ACTIONS", "true")]).unwrap_err();
        assert!(gh.contains("matrix.shard"), "{gh}");
        assert!(p(&[]).is_err());
        assert!(p(&[
            ("CI_NODE_INDEX", "1"),
            ("CI_NODE_TOTAL", "2"),
            ("JOB_COMPLETION_INDEX", "0"),
            ("JOB_COMPLETIONS", "2")
        ])
        .is_err());
        assert_eq!(parse("2/4", &env(&[])).map(|s| (s.k, s.n)), Ok((2, 4)));
        for bad in ["0/4", "5/4", "1/0", "x/2", "3", "1/10001"] {
            assert!(parse(bad, &env(&[])).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_case_keeps_its_shard_whatever_else_is_in_the_campaign() {
        // The shard is a function of the id and N only (FNV-1a's published test vector).
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        let ids: Vec<String> = (0..400).map(|i| format!("case-{i}")).collect();
        let mut counts = [0u32; 4];
        for id in &ids {
            counts[of(id, 4) as usize - 1] += 1;
        }
        // Spread: no shard gets less than half or more than twice its share.
        assert!(
            counts.iter().all(|&c| (50..=200).contains(&c)),
            "{counts:?}"
        );
    }
}
