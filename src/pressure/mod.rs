//! Pressure solvers, the user's speed/accuracy dial: [`wcsph`] (explicit, equation of
//! state) and [`dfsph`] (implicit, iterated to a density tolerance).

pub mod dfsph;
pub mod wcsph;
