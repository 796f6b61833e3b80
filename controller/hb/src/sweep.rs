//! What a slow up-sweep and down-sweep of the parameter follow on a set of branches, and where
//! they jump.
//!
//! A sweep follows stable points along a branch. It leaves the branch only at a located event
//! (a fold or a loss of stability, see [`super::bifurcation`]); there a *lander* (in practice
//! a time simulation started from the event's state, just beyond it) says which periodic state
//! the motion settles on, and the sweep goes on from the branch point that matches it. Where
//! a branch merely ends (it was trimmed where it joins a known branch) the sweep moves onto the
//! matching point of the other branch without a jump.

use super::bifurcation::{Bifurcation, Kind};
use super::continuation::Branch;
use super::HbSolution;

/// A jump of a sweep from one stable part of the branches to another.
#[derive(Clone, Debug, PartialEq)]
pub struct Jump {
    /// Parameter value where the jump happens (the located event).
    pub param: f64,
    /// Branch point the sweep leaves.
    pub from: usize,
    /// Branch point the sweep goes on from (the nearest at or past the landing).
    pub to: usize,
    /// The state at the event the sweep leaves.
    pub departure: HbSolution,
    /// The periodic state the time simulation settled on, at its parameter value.
    pub landing: HbSolution,
    /// What the sweep leaves at.
    pub cause: Kind,
}

/// How a sweep ended.
#[derive(Clone, Debug, PartialEq)]
pub enum SweepEnd {
    /// It reached the end of the range.
    Range,
    /// At this event the motion does not settle on a periodic state.
    NotPeriodic {
        /// Parameter value of the event.
        param: f64,
    },
    /// The motion settles on a periodic state on none of the branches: continue it and sweep
    /// again.
    NewState {
        /// The state, at its own parameter value.
        state: HbSolution,
        /// The event it follows.
        after: f64,
    },
    /// At this event the motion settles on a periodic state that the harmonic balance's
    /// harmonics do not reproduce (more harmonics are needed).
    NotRepresented {
        /// Parameter value of the event.
        param: f64,
    },
    /// The branch ends inside the range (continuation stopped) at this parameter value.
    BranchEnds {
        /// Parameter value.
        param: f64,
    },
}

/// A parameter interval where the sweep's motion is not periodic at the excitation period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gap {
    /// Where the sweep leaves its branch.
    pub from: f64,
    /// Where a time simulation first settles again on a periodic state.
    pub to: f64,
}

/// The path of one sweep: branch indices in the order visited, its jumps and how it ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// Branch point indices, in sweep order.
    pub path: Vec<usize>,
    /// Jumps.
    pub jumps: Vec<Jump>,
    /// Intervals without a periodic state, passed over by the sweep.
    pub gaps: Vec<Gap>,
    /// How it ended.
    pub end: SweepEnd,
}

impl Sweep {
    /// A sweep that visits nothing.
    pub fn empty() -> Sweep {
        Sweep {
            path: vec![],
            jumps: vec![],
            gaps: vec![],
            end: SweepEnd::Range,
        }
    }
}

/// Where the motion goes after an event, as the lander finds it.
#[derive(Clone, Debug, PartialEq)]
pub enum Landing {
    /// It settles on this periodic state (at the lander's parameter value).
    Settled(HbSolution),
    /// It does not settle on a periodic state of the excitation period.
    NotPeriodic,
    /// It settles on a periodic state that the harmonics in use do not reproduce.
    NotRepresented,
}

/// What a sweep needs besides the branches.
pub struct SweepSettings {
    /// Parameter increasing (`true`) or decreasing.
    pub up: bool,
    /// A state matches a branch within this distance, relative to its largest coefficient.
    pub match_tolerance: f64,
    /// The lander starts this fraction of `scale` beyond the event.
    pub beyond: f64,
    /// Where the motion is not periodic, the lander tries again this fraction of `scale`
    /// further on, until the end of the range.
    pub retry: f64,
    /// The range swept, `(lowest, highest)`.
    pub range: (f64, f64),
    /// The length [parameter units] the landing offsets are fractions of: the parameter's
    /// reference span rather than the range swept, so that where a sweep lands does not depend
    /// on how far the range reaches.
    pub scale: f64,
}

/// The sweep's view of the branches.
struct Sweeper<'a, M: Fn(usize) -> f64> {
    branch: &'a Branch,
    events: &'a [Bifurcation],
    settings: &'a SweepSettings,
    measure: M,
    range: (f64, f64),
}

impl<M: Fn(usize) -> f64> Sweeper<'_, M> {
    fn p(&self, i: usize) -> f64 {
        self.branch.points[i].solution.param
    }

    fn stable(&self, i: usize) -> bool {
        self.branch.points[i].stable().unwrap_or(true)
    }

    fn span(&self) -> f64 {
        (self.range.1 - self.range.0).max(1e-300)
    }

    fn forward(&self, a: f64, b: f64) -> bool {
        if self.settings.up {
            b > a
        } else {
            b < a
        }
    }

    fn dir(&self) -> f64 {
        if self.settings.up {
            1.0
        } else {
            -1.0
        }
    }

    fn branch_of(&self, i: usize) -> usize {
        self.branch.breaks.iter().filter(|&&b| b <= i).count()
    }

    /// The first stable point in sweep order; where several branches start at the same
    /// parameter value, the one of smallest response (the state reached from rest).
    fn start(&self) -> Option<usize> {
        let n = self.branch.points.len();
        let first = if self.settings.up {
            self.range.0
        } else {
            self.range.1
        };
        let lead = (0..n).filter(|&i| self.stable(i)).min_by(|&a, &b| {
            (self.p(a) - first)
                .abs()
                .total_cmp(&(self.p(b) - first).abs())
        })?;
        (0..n)
            .filter(|&i| self.stable(i) && (self.p(i) - self.p(lead)).abs() <= 1e-9 * self.span())
            .min_by(|&a, &b| (self.measure)(a).total_cmp(&(self.measure)(b)))
    }

    /// Where no branch is stable at the start of the range: the state a time simulation from
    /// the branch point there settles on — a branch point if it is on one, otherwise a new
    /// state to continue.
    fn start_by_simulation(
        &self,
        land: &mut impl FnMut(&HbSolution, f64) -> Landing,
    ) -> Result<usize, SweepEnd> {
        let first = if self.settings.up {
            self.range.0
        } else {
            self.range.1
        };
        let seed = (0..self.branch.points.len())
            .min_by(|&a, &b| {
                (self.p(a) - first)
                    .abs()
                    .total_cmp(&(self.p(b) - first).abs())
            })
            .ok_or(SweepEnd::Range)?;
        let state = match land(&self.branch.points[seed].solution, self.p(seed)) {
            Landing::Settled(state) => state,
            Landing::NotPeriodic => return Err(SweepEnd::NotPeriodic { param: first }),
            Landing::NotRepresented => return Err(SweepEnd::NotRepresented { param: first }),
        };
        match self.locate(&state, None) {
            Some(j) if self.stable(j) => Ok(j),
            _ => Err(SweepEnd::NewState {
                state,
                after: first,
            }),
        }
    }

    /// The linked neighbour of `cur` that moves the parameter forward, if stable.
    fn next_on_branch(&self, cur: usize) -> Option<usize> {
        self.forward_neighbour(cur).filter(|&j| self.stable(j))
    }

    /// The linked neighbour of `cur` that moves the parameter forward.
    fn forward_neighbour(&self, cur: usize) -> Option<usize> {
        let n = self.branch.points.len();
        [cur.wrapping_sub(1), cur + 1]
            .into_iter()
            .filter(|&j| {
                j < n && self.branch.linked(cur, j) && self.forward(self.p(cur), self.p(j))
            })
            .min_by(|&a, &b| {
                (self.p(a) - self.p(cur))
                    .abs()
                    .total_cmp(&(self.p(b) - self.p(cur)).abs())
            })
    }

    /// The event that ends the stable run at `cur`: one whose points are within three of
    /// `cur` on the same branch, the nearest.
    fn cause(&self, cur: usize) -> Option<&Bifurcation> {
        self.events
            .iter()
            .filter(|e| {
                let (a, b) = e.between;
                self.branch_of(a) == self.branch_of(cur)
                    && a.abs_diff(cur).min(b.abs_diff(cur)) <= 3
                    && !self.forward(e.param, self.p(cur) - self.dir() * 1e-9 * self.span())
            })
            .min_by_key(|e| e.between.0.abs_diff(cur).min(e.between.1.abs_diff(cur)))
    }

    /// The branch point matching `state` (within the tolerance, on a linked segment that
    /// brackets its parameter), on the side ahead of it in sweep order; not on `skip`'s branch.
    fn locate(&self, state: &HbSolution, skip: Option<usize>) -> Option<usize> {
        (1..self.branch.points.len())
            .filter(|&i| skip.is_none_or(|s| self.branch_of(i) != self.branch_of(s)))
            .filter_map(|i| {
                let d = self.branch.segment_distance(i, state)?;
                (d < self.settings.match_tolerance).then_some((i, d))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| {
                let ahead = if self.forward(state.param, self.p(i)) {
                    i
                } else {
                    i - 1
                };
                let other = if ahead == i { i - 1 } else { i };
                if self.stable(ahead) || !self.stable(other) {
                    ahead
                } else {
                    other
                }
            })
    }

    /// From landing point `j`, back along its branch towards the event at `param` while the
    /// points stay stable and ahead of it.
    fn walk_back(&self, mut j: usize, param: f64) -> usize {
        let n = self.branch.points.len();
        loop {
            let back = [j.wrapping_sub(1), j + 1].into_iter().find(|&k| {
                k < n
                    && self.branch.linked(j, k)
                    && self.forward(self.p(k), self.p(j))
                    && self.forward(param, self.p(k))
                    && self.stable(k)
            });
            match back {
                Some(k) => j = k,
                None => return j,
            }
        }
    }

    /// Where a stable run ends at `cur` without an event: the end of the range, or the end of
    /// a branch cut where it joins another (the sweep goes on along that one).
    fn hand_over(&self, cur: usize, path: &[usize]) -> Result<usize, SweepEnd> {
        if self.at_range_end(cur) {
            return Err(SweepEnd::Range);
        }
        let ends = SweepEnd::BranchEnds { param: self.p(cur) };
        if self.forward_neighbour(cur).is_some() {
            return Err(ends);
        }
        match self.locate(&self.branch.points[cur].solution, Some(cur)) {
            Some(j) if !path.contains(&j) => Ok(j),
            _ => Err(ends),
        }
    }

    /// Largest coefficient difference between point `j` and `sol`, relative to `sol`'s largest.
    fn distance(&self, j: usize, sol: &HbSolution) -> f64 {
        let c = &self.branch.points[j].solution.coeffs;
        (c - &sol.coeffs).amax() / sol.coeffs.amax().max(1e-12)
    }

    fn at_range_end(&self, cur: usize) -> bool {
        let end = if self.settings.up {
            self.range.1
        } else {
            self.range.0
        };
        (self.p(cur) - end).abs() <= 1e-6 * self.span()
    }
}

/// Sweeps the parameter along stable points of `branch` (stability computed, `events` from
/// [`super::bifurcation::classify`]). At an event the sweep asks `land(state, beyond)` where
/// the motion goes at parameter `beyond`, starting from the event's `state`, and goes on from
/// the branch point matching the state it settles on. `measure`
/// gives a point's response (the sweep starts on the smallest of coexisting states).
pub fn sweep(
    branch: &Branch,
    events: &[Bifurcation],
    settings: &SweepSettings,
    measure: impl Fn(usize) -> f64,
    mut land: impl FnMut(&HbSolution, f64) -> Landing,
) -> Sweep {
    let range = settings.range;
    let sw = Sweeper {
        branch,
        events,
        settings,
        measure,
        range,
    };
    let first = match sw.start() {
        Some(first) => first,
        None => match sw.start_by_simulation(&mut land) {
            Ok(first) => first,
            Err(end) => {
                return Sweep {
                    end,
                    ..Sweep::empty()
                }
            }
        },
    };
    let mut out = Sweep {
        path: vec![first],
        ..Sweep::empty()
    };
    let mut cur = first;
    out.end = loop {
        let next = match (sw.next_on_branch(cur), sw.cause(cur)) {
            (Some(j), _) => Ok(j),
            (None, None) => sw.hand_over(cur, &out.path),
            (None, Some(event)) => sw.leave(cur, event, &mut land, &mut out),
        };
        match next {
            Ok(j) if !out.path.contains(&j) => {
                out.path.push(j);
                cur = j;
            }
            Ok(_) => break SweepEnd::Range,
            Err(end) => break end,
        }
    };
    out
}

impl<M: Fn(usize) -> f64> Sweeper<'_, M> {
    /// Leaves the stable run ending at `cur` at `event`: where the motion settles (a time
    /// simulation), the branch point the sweep goes on from, and the jump or gap on the way
    /// (recorded in `out`).
    fn leave(
        &self,
        cur: usize,
        event: &Bifurcation,
        land: &mut impl FnMut(&HbSolution, f64) -> Landing,
        out: &mut Sweep,
    ) -> Result<usize, SweepEnd> {
        let state = land_beyond(self, event, land)?;
        // After a stretch without a periodic state the sweep resumes where it settled.
        let gap =
            (state.param - event.param).abs() > 1.5 * self.settings.beyond * self.settings.scale;
        let resume = if gap {
            out.gaps.push(Gap {
                from: event.param,
                to: state.param,
            });
            state.param
        } else {
            event.param
        };
        let Some(j) = self.locate(&state, None) else {
            return Err(SweepEnd::NewState {
                state,
                after: event.param,
            });
        };
        let j = self.walk_back(j, resume);
        // Not a jump: a loss of stability the motion passes over on the same branch, or a
        // branch point where it goes on continuously along the branch that starts there.
        let same = self.branch_of(j) == self.branch_of(cur) && cur.abs_diff(j) <= 4;
        let continuous =
            !gap && self.distance(j, &event.solution) < 5.0 * self.settings.match_tolerance;
        if !same && !continuous {
            out.jumps.push(Jump {
                param: event.param,
                from: cur,
                to: j,
                departure: event.solution.clone(),
                landing: state,
                cause: event.kind,
            });
        }
        Ok(j)
    }
}

/// The periodic state the motion settles on past `event`: just beyond it, or where the motion
/// is not periodic there, at steps of `retry` further on.
fn land_beyond<M: Fn(usize) -> f64>(
    sw: &Sweeper<'_, M>,
    event: &Bifurcation,
    land: &mut impl FnMut(&HbSolution, f64) -> Landing,
) -> Result<HbSolution, SweepEnd> {
    let s = sw.settings;
    let end = if s.up { sw.range.1 } else { sw.range.0 };
    let mut offset = s.beyond;
    loop {
        let beyond = event.param + sw.dir() * offset * s.scale;
        if sw.forward(end, beyond) {
            return Err(SweepEnd::NotPeriodic { param: event.param });
        }
        match land(&event.solution, beyond) {
            Landing::Settled(state) => return Ok(state),
            Landing::NotRepresented => return Err(SweepEnd::NotRepresented { param: event.param }),
            Landing::NotPeriodic => offset += s.retry,
        }
    }
}
