//! The result of a frequency (or other parameter) response: a [`Curve`] of branches with
//! their stability, the sweeps over them and typed [`Event`]s, and the queries analyses ask of
//! it (the state a sweep is in, the highest stable peak).

use super::Direction;
use crate::plants::{PlantFamily, PlantSystem};
use qzs_hb::bifurcation::Bifurcation;
use qzs_hb::continuation::{Branch, Family, StopReason};
use qzs_hb::stability::critical_multiplier;
use qzs_hb::sweep::{Gap, Jump, Sweep};
use qzs_hb::{amplitude_phase, HarmonicBalance, HbSolution, Oscillator};
use qzs_model::spring::{StrokeLimits, StrokeProblem};
use qzs_model::variables::Var;

/// Something that happens along a curve.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A located fold or bifurcation of a branch.
    Bifurcation(Bifurcation),
    /// A sweep leaves a stable part of the branches (at a fold or a loss of stability) and
    /// lands where a time simulation from there settles.
    Jump {
        /// Which sweep.
        direction: Direction,
        /// Where from and to.
        jump: Jump,
    },
    /// A sweep's time simulation settled on a periodic state on none of the branches; it was
    /// continued as a new branch.
    BranchSwitched {
        /// Parameter value of the event the sweep left at.
        param: f64,
        /// Constant term of the sensor stroke u on the new state [m].
        sensor_offset: f64,
    },
    /// Time simulation from an event does not settle on a periodic orbit up to the end of the
    /// range.
    NotPeriodic {
        /// Which sweep.
        direction: Direction,
        /// Parameter value.
        param: f64,
    },
    /// The sweep's motion is not periodic between two parameter values; the sweep goes on
    /// where it settles again.
    NotPeriodicBetween {
        /// Which sweep.
        direction: Direction,
        /// The interval.
        gap: Gap,
    },
    /// A sweep's time simulation settles on a periodic state that H harmonics do not
    /// reproduce.
    NotRepresented {
        /// Which sweep.
        direction: Direction,
        /// Parameter value of the event.
        param: f64,
    },
    /// A sweep ends inside the range because the branch it follows ends there.
    SweepEnds {
        /// Which sweep.
        direction: Direction,
        /// Parameter value.
        param: f64,
    },
    /// Continuation ended early.
    Stopped(StopReason),
    /// Stable states beyond the sensor stroke's validity limit.
    Stroke {
        /// Parameter values of the stable points beyond the limit: lowest and highest.
        from: f64,
        /// Highest.
        to: f64,
        /// Number of such points.
        points: usize,
        /// The largest stroke's problem.
        problem: StrokeProblem,
    },
    /// λ0 > λ0*: the sensor is bistable (at least at one end of the range).
    Bistable {
        /// Linear stiffness β [N/m] (negative) there.
        beta: f64,
        /// The parameter value (range end) where it is bistable.
        at: f64,
        /// The wells' stroke u* [m], where in-well states were found from the static off-centre
        /// equilibrium.
        well: Option<f64>,
    },
    /// The convergence check in the number of harmonics.
    Convergence(Convergence),
    /// A detached branch (an isola, or a branch reaching the range's ends that neither end
    /// continues into): found from amplified states, not from the range's ends, so no sweep
    /// from rest reaches it.
    Detached {
        /// Lowest parameter value on it.
        from: f64,
        /// Highest.
        to: f64,
        /// Whether it closes on itself.
        isola: bool,
    },
}

/// The check of the number of harmonics: points re-solved with more harmonics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Convergence {
    /// Harmonics used.
    pub harmonics: usize,
    /// Harmonics of the check.
    pub check: usize,
    /// Largest change of a first-harmonic amplitude, relative to the output's largest
    /// amplitude on the curve.
    pub change: f64,
    /// Where it is largest.
    pub param: f64,
    /// Whether it is within the tolerance.
    pub converged: bool,
    /// Whether H was chosen automatically.
    pub automatic: bool,
}

/// One computed curve.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// The family continued.
    pub family: PlantFamily,
    /// The branches, joined.
    pub branch: Branch,
    /// Located folds and bifurcations (empty without stability).
    pub bifurcations: Vec<Bifurcation>,
    /// Up-sweep path (empty without stability).
    pub up: Sweep,
    /// Down-sweep path (empty without stability).
    pub down: Sweep,
    /// What happens along the curve.
    pub events: Vec<Event>,
    /// Whether each branch point's sensor stroke is within the validity limit.
    pub valid: Vec<bool>,
    /// Newton's settings of the solves at requested values.
    pub newton: qzs_hb::NewtonSettings,
}

impl Curve {
    /// The system at branch point `i`.
    pub fn system(&self, i: usize) -> PlantSystem {
        self.family.system(self.branch.points[i].solution.param)
    }

    /// Harmonic coefficients of `output` at branch point `i`.
    pub fn coeffs(&self, output: Var, i: usize) -> Vec<f64> {
        self.system(i)
            .output_coeffs(&self.branch.points[i].solution, output)
    }

    /// Amplitude and phase [rad] of the first harmonic of `output` at branch point `i`.
    pub fn first_harmonic(&self, output: Var, i: usize) -> (f64, f64) {
        self.first_harmonic_of(&self.branch.points[i].solution, output)
    }

    /// Amplitude and phase [rad] of the first harmonic of `output` in solution `sol` of this
    /// curve's family.
    pub fn first_harmonic_of(&self, sol: &HbSolution, output: Var) -> (f64, f64) {
        let c = self.family.system(sol.param).output_coeffs(sol, output);
        amplitude_phase(c[1], c[2])
    }

    /// Branch number (1-based) of point `i`.
    pub fn branch_of(&self, i: usize) -> usize {
        self.branch.breaks.iter().filter(|&&b| b <= i).count() + 1
    }

    /// Number of coexisting branches.
    pub fn branch_count(&self) -> usize {
        self.branch.breaks.len() + 1
    }

    /// The convergence check in H, once computed.
    pub fn convergence(&self) -> Option<Convergence> {
        self.events.iter().find_map(|e| match e {
            Event::Convergence(k) => Some(*k),
            _ => None,
        })
    }

    /// Whether branch switching found a coexisting periodic state.
    pub fn switched(&self) -> bool {
        self.events
            .iter()
            .any(|e| matches!(e, Event::BranchSwitched { .. }))
    }

    pub(super) fn hb(&self) -> HarmonicBalance {
        let mut hb = HarmonicBalance::new(self.branch.harmonics);
        hb.newton = self.newton;
        hb
    }

    /// The solution at parameter value `at`, solved from branch points `i` and `j` (linked:
    /// from the interpolated guess; otherwise from `i`). `None` where Newton fails or lands
    /// off the branch.
    pub fn solve_between(&self, i: usize, j: usize, at: f64) -> Option<HbSolution> {
        let (p, q) = (
            &self.branch.points[i].solution,
            &self.branch.points[j].solution,
        );
        let guess = if self.branch.linked(i, j) && q.param != p.param {
            let s = ((at - p.param) / (q.param - p.param)).clamp(0.0, 1.0);
            &p.coeffs + (&q.coeffs - &p.coeffs) * s
        } else {
            p.coeffs.clone()
        };
        let sys = self.family.system(at);
        let (c, _) = self.hb().solve(&sys, &guess).ok()?;
        let scale = guess.amax().max(1e-12);
        ((&c - &guess).amax() < 0.2 * scale).then(|| HbSolution {
            omega: sys.omega(),
            param: at,
            coeffs: c,
            harmonics: self.branch.harmonics,
        })
    }

    /// Whether the sensor stroke max |u(t)| of state `sol` exceeds `limits`.
    pub fn stroke_problem(&self, sol: &HbSolution, limits: &StrokeLimits) -> Option<StrokeProblem> {
        let sys = self.family.system(sol.param);
        let stroke = peak_value(&sys.output_coeffs(sol, Var::SensorU));
        sys.params.sensor.spring.check_stroke_within(stroke, limits)
    }
}

/// The largest `|y(t)|` over one period of the signal with harmonic coefficients `c`
/// (`[c0, a1, b1, …]`), sampled at 32 points per highest harmonic.
pub fn peak_value(c: &[f64]) -> f64 {
    let h = c.len() / 2;
    if h == 0 {
        return c[0].abs();
    }
    with_peak_table(h, |table| {
        table
            .chunks_exact(h)
            .map(|row| {
                let y: f64 = row
                    .iter()
                    .enumerate()
                    .map(|(i, (co, si))| c[2 * i + 1] * co + c[2 * i + 2] * si)
                    .sum();
                (c[0] + y).abs()
            })
            .fold(0.0, f64::max)
    })
}

/// `f` on the table of `(cos kθ_j, sin kθ_j)` for the `32·h` samples θ_j of one
/// period (row j, column k − 1), computed once per thread and H: `peak_value` runs on every
/// point of every curve.
fn with_peak_table<R>(h: usize, f: impl FnOnce(&[(f64, f64)]) -> R) -> R {
    /// One table: `(cos, sin)` per sample and harmonic.
    type Table = std::rc::Rc<[(f64, f64)]>;
    thread_local! {
        static TABLES: std::cell::RefCell<Vec<Table>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let n = 32 * h;
    let table = TABLES.with(|t| {
        let mut t = t.borrow_mut();
        if let Some(known) = t.iter().find(|tab| tab.len() == n * h) {
            return known.clone();
        }
        let made: Table = (0..n)
            .flat_map(|j| {
                let th = 2.0 * std::f64::consts::PI * j as f64 / n as f64;
                (1..=h).map(move |k| ((k as f64 * th).cos(), (k as f64 * th).sin()))
            })
            .collect();
        t.push(made.clone());
        made
    });
    f(&table)
}

impl Event {
    /// Whether the event is a warning about the result (validity, bistability, an early stop,
    /// a sweep that cannot be followed, H not converged).
    pub fn is_warning(&self) -> bool {
        match self {
            Event::Stroke { .. }
            | Event::Bistable { .. }
            | Event::Detached { .. }
            | Event::Stopped(_)
            | Event::NotPeriodic { .. }
            | Event::NotRepresented { .. }
            | Event::NotPeriodicBetween { .. }
            | Event::SweepEnds { .. } => true,
            Event::Convergence(c) => !c.converged,
            Event::Bifurcation(_) | Event::Jump { .. } | Event::BranchSwitched { .. } => false,
        }
    }
}

/// The state the sweep in `direction` is in at parameter value `at`, solved there (not
/// interpolated) from the bracketing points of its path; after a jump, on the branch it
/// landed on. `None` outside the swept range or without stability.
pub fn sweep_state(curve: &Curve, at: f64, direction: Direction) -> Option<HbSolution> {
    let up = direction == Direction::Up;
    let sw = if up { &curve.up } else { &curve.down };
    let w = |i: usize| curve.branch.points[i].solution.param;
    let pair = sw.path.windows(2).find(|pair| {
        let (lo, hi) = if up {
            (w(pair[0]), w(pair[1]))
        } else {
            (w(pair[1]), w(pair[0]))
        };
        lo <= at && at <= hi
    })?;
    let (i, j) = (pair[0], pair[1]);
    let (a, b) = match sw.jumps.iter().find(|jp| jp.from == i && jp.to == j) {
        // Before the jump: on the branch it leaves; after: on the one it lands on.
        Some(jp) if (at - jp.param) * (w(i) - jp.param) >= 0.0 => (i, i),
        Some(_) => (j, j),
        None => (i, j),
    };
    curve.solve_between(a, b, at)
}

/// First harmonic `(amplitude, phase)` of `output` at parameter value `at` on the path the
/// sweep in `direction` follows (see [`sweep_state`]).
pub fn sweep_at(curve: &Curve, output: Var, at: f64, direction: Direction) -> Option<(f64, f64)> {
    sweep_state(curve, at, direction).map(|s| curve.first_harmonic_of(&s, output))
}

/// The highest first-harmonic amplitude of `output` on stable points: `(amplitude, ω)`.
pub fn stable_peak(curve: &Curve, output: Var) -> Option<(f64, f64)> {
    (0..curve.branch.points.len())
        .filter(|&i| curve.branch.points[i].stable() == Some(true))
        .map(|i| {
            (
                curve.first_harmonic(output, i).0,
                curve.branch.points[i].solution.omega,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// The highest first-harmonic amplitude of `output` on stable points within the stroke
/// validity limit: `(amplitude, ω)`.
pub fn stable_valid_peak(curve: &Curve, output: Var) -> Option<(f64, f64)> {
    (0..curve.branch.points.len())
        .filter(|&i| curve.branch.points[i].stable() == Some(true) && curve.valid[i])
        .map(|i| {
            (
                curve.first_harmonic(output, i).0,
                curve.branch.points[i].solution.omega,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// Every stable state at parameter value `at`: on each linked pair of stable branch points
/// whose values bracket it, the state solved at `at` from them (and confirmed stable there).
pub fn stable_states_at(curve: &Curve, at: f64) -> Vec<HbSolution> {
    let pts = &curve.branch.points;
    (1..pts.len())
        .filter(|&i| curve.branch.linked(i - 1, i))
        .filter(|&i| pts[i - 1].stable() == Some(true) && pts[i].stable() == Some(true))
        .filter(|&i| (pts[i - 1].solution.param - at) * (pts[i].solution.param - at) <= 0.0)
        .filter_map(|i| curve.solve_between(i - 1, i, at))
        .filter(|s| {
            let mu = critical_multiplier(&curve.family.system(at), s);
            mu.norm() < 1.0 + qzs_hb::stability::MARGIN
        })
        .collect()
}
