//! Helpers shared by the integration tests (each test file that needs them declares
//! `mod common;`).

use sphlab::sim::Fluid;

/// Each particle's mass, found by id, is the one it started with (`mass0`, indexed by
/// id). The solver only ever permutes the per-particle arrays, so a sum over the mass
/// array cannot change; this sees a mass that moved to another particle in a re-sort,
/// and an id lost or doubled.
pub fn mass_kept_by_id(f: &Fluid, mass0: &[f32]) -> Result<(), String> {
    if f.id.len() != mass0.len() || f.mass.len() != mass0.len() {
        return Err(format!("{} ids and {} masses for {} particles", f.id.len(), f.mass.len(), mass0.len()));
    }
    let mut seen = vec![false; mass0.len()];
    for (&id, &m) in f.id.iter().zip(&f.mass) {
        let i = id as usize;
        if i >= mass0.len() || std::mem::replace(&mut seen[i], true) {
            return Err(format!("id {id} is out of range or held by two particles"));
        }
        if m.to_bits() != mass0[i].to_bits() {
            return Err(format!("particle {id} has mass {m}, it started with {}", mass0[i]));
        }
    }
    Ok(())
}

/// The masses indexed by id.
pub fn masses_by_id(f: &Fluid) -> Vec<f32> {
    let mut by_id = vec![f32::NAN; f.len()];
    for (&id, &m) in f.id.iter().zip(&f.mass) {
        by_id[id as usize] = m;
    }
    by_id
}
