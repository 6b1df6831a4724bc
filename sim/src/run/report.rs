//! The run report: a table for people laid out like the report's Tables 7.3 and 7.4 with the
//! report's figures beside ours, JSON for machines, and an SVG of planned vs executed tip paths
//! ([`super::paths_svg`]).

use super::trial::{RunOptions, SetupFailure, TrialResult, TrialRuns};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The report's Table 7.3 summary: 14 trials, 50 % four-throw success, 86.3 % single-throw
/// success, 384 s mean four-throw time (383 s in Table 7.4).
pub const REPORT_FOUR_THROW_SUCCESS: f64 = 0.50;
/// Report: single-throw success rate.
pub const REPORT_SINGLE_THROW_SUCCESS: f64 = 0.863;
/// Report: average four-throw task time, s (Table 7.4).
pub const REPORT_FOUR_THROW_TIME: f64 = 383.0;
/// Report: average one-throw time, s (Table 7.4).
pub const REPORT_ONE_THROW_TIME: f64 = 112.33;
/// Report: four-throw successes and trials of Table 7.3 (7 of 14).
pub const REPORT_FOUR_THROW_COUNTS: (usize, usize) = (7, 14);
/// Report: throws completed and attempted of Table 7.3 (44 of 51: the 86.3 %).
pub const REPORT_SINGLE_THROW_COUNTS: (usize, usize) = (44, 51);

/// The normal quantile of a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score 95 % interval `[lo, hi]` of a rate of `successes` in `trials` (`None` for no
/// trials, or more successes than trials). Unlike the normal approximation it stays inside
/// [0, 1] and is honest at 0 % and 100 % (0 of 10: [0, 27.8 %]).
pub fn wilson_interval(successes: usize, trials: usize) -> Option<[f64; 2]> {
    if trials == 0 || successes > trials {
        return None;
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = Z95 * Z95;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = Z95 / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // the ends are exact at 0 % and 100 % (rounding would leave 1 − 1e-16)
    let lo = if successes == 0 { 0.0 } else { centre - half };
    let hi = if successes == trials {
        1.0
    } else {
        centre + half
    };
    Some([lo.max(0.0), hi.min(1.0)])
}

/// JIGSAWS operators of Table 7.4: (name, one-throw s, four-throw s).
pub const JIGSAWS: [(&str, f64, f64); 3] = [
    ("Expert", 19.03, 87.02),
    ("Intermediate", 18.57, 87.89),
    ("Novice", 32.14, 136.85),
];

/// The first-failure mode of a trial whose lab set-up failed ([`SetupFailure`]).
pub const SETUP_FAILURE_MODE: &str = "lab set-up";

/// Aggregate figures of a set of trials.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Trials run.
    pub trials: usize,
    /// Fraction of trials with all four throws completed.
    pub four_throw_success: f64,
    /// Wilson 95 % interval of `four_throw_success`.
    pub four_throw_interval: Option<[f64; 2]>,
    /// Completed throws / attempted throws. A throw counts as completed when the world judged it
    /// and every earlier throw of its trial a success (`TrialResult::throws_completed`): a
    /// throw that tore the tissue unnoticed makes the later ones of its trial count as failed
    /// too (conservative).
    pub single_throw_success: f64,
    /// Wilson 95 % interval of `single_throw_success` (over the attempted throws).
    pub single_throw_interval: Option<[f64; 2]>,
    /// Mean throws completed.
    pub mean_throws_completed: f64,
    /// Mean simulated task time of successful trials, s.
    pub mean_success_time: Option<f64>,
    /// Mean simulated time of a completed throw, s.
    pub mean_throw_time: Option<f64>,
    /// Median wall time per trial, s.
    pub median_wall_time: f64,
    /// Count of first failures by mode.
    pub failure_modes: Vec<(String, usize)>,
}

impl Summary {
    /// Summarises `results` and the trials whose lab set-up failed (failed trials with no
    /// throw attempted, their first failure "lab set-up").
    pub fn of(results: &[TrialResult], setup_failures: &[SetupFailure]) -> Self {
        let trials = results.len() + setup_failures.len();
        let n = trials.max(1) as f64;
        let ok: Vec<&TrialResult> = results.iter().filter(|r| r.success).collect();
        let attempted: usize = results.iter().map(|r| r.throws_attempted).sum();
        let completed: usize = results.iter().map(|r| r.throws_completed).sum();
        let throw_times: Vec<f64> = results
            .iter()
            .flat_map(|r| {
                r.task
                    .throws
                    .iter()
                    .take(r.throws_completed)
                    .map(|t| t.duration)
            })
            .collect();
        let mut walls: Vec<f64> = results.iter().map(|r| r.wall_time).collect();
        walls.sort_by(f64::total_cmp);
        let mut modes: Vec<(String, usize)> = Vec::new();
        let lab = setup_failures
            .iter()
            .map(|_| SETUP_FAILURE_MODE.to_string());
        for m in results
            .iter()
            .filter_map(|r| r.failure_mode.clone())
            .chain(lab)
        {
            match modes.iter_mut().find(|(k, _)| *k == m) {
                Some((_, c)) => *c += 1,
                None => modes.push((m, 1)),
            }
        }
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        Self {
            trials,
            four_throw_success: ok.len() as f64 / n,
            four_throw_interval: wilson_interval(ok.len(), trials),
            single_throw_success: if attempted > 0 {
                completed as f64 / attempted as f64
            } else {
                0.0
            },
            single_throw_interval: wilson_interval(completed, attempted),
            mean_throws_completed: completed as f64 / n,
            mean_success_time: mean(&ok.iter().map(|r| r.sim_time).collect::<Vec<_>>()),
            mean_throw_time: mean(&throw_times),
            median_wall_time: walls.get(walls.len() / 2).copied().unwrap_or(0.0),
            failure_modes: modes,
        }
    }
}

/// The scenario(s) of a run, for the table's title: the name, or how many and the first.
fn scenario_names(opts: &RunOptions) -> String {
    match opts.scenarios.as_slice() {
        [] => "default".into(),
        [one] => format!("{:?}", one.name),
        [first, .., last] => format!(
            "{} scenarios {:?} .. {:?}",
            opts.scenarios.len(),
            first.name,
            last.name
        ),
    }
}

/// The Table 7.3 / 7.4 text for people.
pub fn table(
    opts: &RunOptions,
    results: &[TrialResult],
    setup_failures: &[SetupFailure],
) -> String {
    let s = Summary::of(results, setup_failures);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Multi-throw suturing in simulation (SNAP {}, top speed {:.0} mm/s, scenario {}, arms {:?}, perception {:?}, planner {:?})",
        if opts.snap { "on" } else { "off" },
        opts.speed * 1e3,
        scenario_names(opts),
        opts.arms,
        opts.perception,
        opts.planner
    );
    let _ = writeln!(
        out,
        "\nTable 7.3 (ours): per trial (mode: the world's class of the first failure, by what \
         physically happened; FSM mode: the state machine's own)"
    );
    let _ = writeln!(
        out,
        "{:>5}  {:>8}  {:>17}  {:>6}  {:>8}  {:>8}  {:>6}  {:>9}  {:>7}",
        "trial",
        "4-throw",
        "throws done(att.)",
        "mode",
        "FSM mode",
        "trans x",
        "pitch",
        "time (s)",
        "wall s"
    );
    for r in results {
        let _ = writeln!(
            out,
            "{:>5}  {:>8}  {:>11} ({})  {:>6}  {:>8}  {:>5.0} mm  {:>3.0} mm  {:>9}  {:>7.1}",
            r.trial + 1,
            if r.success { "Success" } else { "Failure" },
            r.throws_completed,
            r.throws_attempted,
            r.failure_mode.as_deref().unwrap_or("-"),
            r.fsm_failure_mode.as_deref().unwrap_or("-"),
            r.translation * 1e3,
            opts.scenario_of(r.trial).suture.pitch * 1e3,
            if r.success {
                format!("{:.0}", r.sim_time)
            } else {
                "-".into()
            },
            r.wall_time
        );
    }
    for f in setup_failures {
        let _ = writeln!(
            out,
            "{:>5}  {:>8}  lab set-up failed: {}",
            f.trial + 1,
            "Failure",
            f.reason
        );
    }
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    // a rate with its Wilson 95 % interval, e.g. "98.0 % [93.0, 99.4]"
    let rate = |v: f64, ci: Option<[f64; 2]>| match ci {
        Some([lo, hi]) => format!("{} [{:.1}, {:.1}]", pct(v), 100.0 * lo, 100.0 * hi),
        None => pct(v),
    };
    let report_rate = |(k, n): (usize, usize)| rate(k as f64 / n as f64, wilson_interval(k, n));
    let _ = writeln!(
        out,
        "\n{:<34} {:>22} {:>22}",
        "(rates: Wilson 95 % intervals)", "ours", "report"
    );
    let _ = writeln!(
        out,
        "{:<34} {:>22} {:>22}",
        "four-throw success",
        rate(s.four_throw_success, s.four_throw_interval),
        report_rate(REPORT_FOUR_THROW_COUNTS)
    );
    let _ = writeln!(
        out,
        "{:<34} {:>22} {:>22}",
        "single-throw success",
        rate(s.single_throw_success, s.single_throw_interval),
        report_rate(REPORT_SINGLE_THROW_COUNTS)
    );
    let _ = writeln!(
        out,
        "{:<34} {:>22.2} {:>22}",
        "mean throws completed", s.mean_throws_completed, "3.14"
    );
    let modes: Vec<String> = s
        .failure_modes
        .iter()
        .map(|(m, c)| format!("{m} {c}"))
        .collect();
    let _ = writeln!(
        out,
        "{:<34} {:>22} {:>22}",
        "first failures",
        if modes.is_empty() {
            "-".into()
        } else {
            modes.join(", ")
        },
        "G.P. 5, H.O. 1, N.I. 1"
    );
    let _ = writeln!(
        out,
        "\nTable 7.4: time per throw and per four-throw task (s)"
    );
    let _ = writeln!(
        out,
        "{:<28} {:>14} {:>14}",
        "operator", "1 throw", "4 throws"
    );
    for (name, one, four) in JIGSAWS {
        let _ = writeln!(
            out,
            "{:<28} {:>14.2} {:>14.2}",
            format!("{name} (JIGSAWS)"),
            one,
            four
        );
    }
    let _ = writeln!(
        out,
        "{:<28} {:>14.2} {:>14.2}",
        "Autonomous (report)", REPORT_ONE_THROW_TIME, REPORT_FOUR_THROW_TIME
    );
    let f = |v: Option<f64>| v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into());
    let _ = writeln!(
        out,
        "{:<28} {:>14} {:>14}",
        "Autonomous (ours, simulated)",
        f(s.mean_throw_time),
        f(s.mean_success_time)
    );
    if let Some(t) = s.mean_success_time {
        let _ = writeln!(
            out,
            "\nTo reach the expert's 87 s the task would need {:.1}x its speed (top speed {:.0} mm/s if time scaled with speed).",
            t / 87.02,
            opts.speed * 1e3 * t / 87.02
        );
    }
    let _ = writeln!(
        out,
        "median wall time per trial: {:.1} s",
        s.median_wall_time
    );
    out
}

/// Writes `report.txt` (the table), `report.json` (options, summary and every trial) and
/// `paths.svg` into `dir`, and returns the table.
///
/// # Errors
/// I/O or serialisation errors.
pub fn write_outputs(dir: &Path, opts: &RunOptions, runs: &TrialRuns) -> std::io::Result<String> {
    let (results, setup_failures) = (&runs.results[..], &runs.setup_failures[..]);
    std::fs::create_dir_all(dir)?;
    let text = table(opts, results, setup_failures);
    std::fs::write(dir.join("report.txt"), &text)?;
    #[derive(Serialize)]
    struct Json<'a> {
        options: &'a RunOptions,
        summary: Summary,
        trials: &'a [TrialResult],
        setup_failures: &'a [SetupFailure],
    }
    let json = serde_json::to_string_pretty(&Json {
        options: opts,
        summary: Summary::of(results, setup_failures),
        trials: results,
        setup_failures,
    })
    .map_err(std::io::Error::other)?;
    std::fs::write(dir.join("report.json"), json)?;
    std::fs::write(dir.join("paths.svg"), super::paths_svg::svg(opts, results))?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_newcombe_1998() {
        // Newcombe, "Two-sided confidence intervals for the single proportion", Stat. Med. 17
        // (1998), Table I, method 3 (Wilson score, no continuity correction)
        for (k, n, lo, hi) in [
            (81, 263, 0.2553, 0.3662),
            (15, 148, 0.0624, 0.1605),
            (0, 20, 0.0, 0.1611),
            (1, 29, 0.0061, 0.1718),
        ] {
            let [l, h] = wilson_interval(k, n).unwrap();
            assert!(
                (l - lo).abs() < 5e-5 && (h - hi).abs() < 5e-5,
                "{k}/{n}: [{l:.5}, {h:.5}], expected [{lo}, {hi}]"
            );
        }
        // symmetric about ½ for k and n − k
        let [l, h] = wilson_interval(5, 10).unwrap();
        assert!((l + h - 1.0).abs() < 1e-12 && (l - 0.2366).abs() < 5e-5);
        // all successes: the upper end is 1, the lower one is not
        let [l, h] = wilson_interval(10, 10).unwrap();
        assert!(h == 1.0 && (l - 0.7225).abs() < 5e-5, "[{l}, {h}]");
        assert_eq!(wilson_interval(0, 0), None);
        assert_eq!(wilson_interval(3, 2), None);
    }

    #[test]
    fn a_trial_whose_lab_set_up_failed_counts_as_a_failed_trial() {
        let failed = [SetupFailure {
            trial: 0,
            seed: 1,
            scenario: "default".into(),
            reason: "camera-to-robot registration: arm 1's bead seen at 3 of 8 poses".into(),
        }];
        let s = Summary::of(&[], &failed);
        assert_eq!(s.trials, 1);
        assert_eq!(s.four_throw_success, 0.0);
        assert_eq!(s.failure_modes, vec![(SETUP_FAILURE_MODE.to_string(), 1)]);
        let t = table(&RunOptions::default(), &[], &failed);
        assert!(
            t.contains("lab set-up failed: camera-to-robot registration"),
            "{t}"
        );
    }

    #[test]
    fn the_reports_own_rates_carry_wide_intervals() {
        // 7 of 14 four-throw successes and 44 of 51 throws (Table 7.3)
        let [l, h] = wilson_interval(7, 14).unwrap();
        assert!((l - 0.2680).abs() < 5e-5 && (h - 0.7320).abs() < 5e-5);
        let (k, n) = REPORT_SINGLE_THROW_COUNTS;
        assert!((k as f64 / n as f64 - REPORT_SINGLE_THROW_SUCCESS).abs() < 5e-4);
        let (k, n) = REPORT_FOUR_THROW_COUNTS;
        assert!((k as f64 / n as f64 - REPORT_FOUR_THROW_SUCCESS).abs() < 1e-12);
    }
}
