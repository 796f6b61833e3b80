//! The state vector shared by both plants and the forcing acting on it.
//!
//! Layout `[x_wheel, v_wheel, x_body, v_body, x_sensor, v_sensor]`: absolute displacements [m]
//! and velocities [m/s], positive up. In the platform plant the "body" is the platform `M1`
//! and the wheel entries stay zero (the base is prescribed by the road).

/// Number of entries in the state vector.
pub const N_STATES: usize = 6;
/// Index of the wheel displacement (quarter car only).
pub const WHEEL_X: usize = 0;
/// Index of the wheel velocity (quarter car only).
pub const WHEEL_V: usize = 1;
/// Index of the body (platform) displacement.
pub const BODY_X: usize = 2;
/// Index of the body (platform) velocity.
pub const BODY_V: usize = 3;
/// Index of the sensor-mass displacement.
pub const SENSOR_X: usize = 4;
/// Index of the sensor-mass velocity.
pub const SENSOR_V: usize = 5;

/// A state vector.
pub type State<T> = [T; N_STATES];

/// `∂ẋᵢ/∂xⱼ` of the state derivative at one state, row `i`, column `j` [1/s, 1/s²].
pub type Jacobian = [[f64; N_STATES]; N_STATES];

/// Nominal magnitude of each state entry (`modelDescription.xml`'s `nominal`, and
/// `fmi2GetNominalsOfContinuousStates`): 1 mm for the displacements, 1 cm/s for the velocities,
/// at or below the motion of either plant's operating points (road amplitudes 3–35 mm). A
/// Model Exchange solver scales its absolute tolerance by these; with 1 for every entry it
/// would allow errors larger than the motion itself (fmusim was 8 % off on the platform).
pub const NOMINALS: State<f64> = [1e-3, 1e-2, 1e-3, 1e-2, 1e-3, 1e-2];

/// What drives the plant at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Forcing<T> {
    /// Road (base) displacement z [m].
    pub z: T,
    /// Road (base) velocity ż [m/s].
    pub zdot: T,
    /// External actuator force [N], same sign convention as the feedback force g.
    pub f_ext: T,
}
