//! SPH pair physics as named pure functions, in the spirit of SWIFT's `hydro_iact.h`.
//!
//! Each function is the contribution of one neighbour `j` to particle `i`, given the pair's
//! geometry ([`crate::pairs::Pair`]) and the per-particle values it needs; the systems run
//! them inside the one neighbour loop of [`crate::pairs`]. They are generic over the kernel
//! type, so a kernel costs no dispatch per pair, and the choices that do not change within a
//! run (grad-h or the paper's averaged form) are type parameters too, fixed outside the loop.
//!
//! * [`density`]: the density sum, its `h` derivative and the velocity derivatives;
//! * [`force`]: the momentum and energy equations;
//! * [`eos`]: the equations of state;
//! * [`viscosity`]: the artificial viscosity as a value with its own parameters;
//! * [`conductivity`]: the artificial conductivity, a type of the force loop;
//! * [`switches`]: the time-dependent viscosity switches, per-particle formulas.

pub mod conductivity;
pub mod density;
pub mod eos;
pub mod force;
pub mod settings;
pub mod switches;
pub mod viscosity;
