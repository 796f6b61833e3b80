//! Seeding of the QZS sensor's in-well branches: the states a continuation from the range's
//! ends does not reach (the sensor mass in one well of its bistable spring).

use crate::plants::PlantFamily;
use qzs_hb::continuation::Family;
use qzs_hb::{HarmonicBalance, HbSolution, Oscillator};
use qzs_model::variables::Var;

/// A bistable sensor's in-well state at the range end `at`: harmonic balance from the static
/// off-centre equilibrium (the spring's zero-force stroke u*), to be continued over the range
/// (one well; the other is its mirror image). Returns u* and the state; `None` where the
/// solve does not stay in the well.
pub(super) fn in_well_seed(
    hb: &HarmonicBalance,
    family: &PlantFamily,
    at: f64,
) -> Option<(f64, HbSolution)> {
    let sys = family.system(at);
    let spring = sys.params.sensor.spring;
    let limit = spring.l0 * 0.999;
    let grid: Vec<f64> = (1..=400).map(|k| limit * k as f64 / 400.0).collect();
    let root = grid
        .windows(2)
        .find(|w| spring.force(w[0]) * spring.force(w[1]) <= 0.0)?;
    let (mut a, mut b) = (root[0], root[1]);
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if spring.force(a) * spring.force(m) <= 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    let mut guess = sys.linear_guess(hb);
    guess[sys.sensor() * hb.per_dof()] += 0.5 * (a + b);
    let (coeffs, _) = hb.solve(&sys, &guess).ok()?;
    let seed = HbSolution {
        omega: sys.omega(),
        param: at,
        coeffs,
        harmonics: hb.harmonics,
    };
    let offset = sys.output_coeffs(&seed, Var::SensorU)[0];
    if offset.abs() < 0.25 * (a + b) {
        return None;
    }
    Some((0.5 * (a + b), seed))
}
