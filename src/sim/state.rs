//! Bit-level fingerprints of the simulated state, for determinism checks: the same seed and build must give the
//! same hash.

use std::hash::{Hash, Hasher};

use rapier3d::prelude::*;

/// Hashes the raw bits of every body's pose and velocity (in handle order) and every multibody joint coordinate.
/// `DefaultHasher::new()` uses fixed keys, so the value is stable within one build.
pub fn hash_world(world: &PhysicsWorld) -> u64 {
    let mut h = std::hash::DefaultHasher::new();
    for (handle, rb) in world.bodies.iter() {
        handle.into_raw_parts().hash(&mut h);
        let p = rb.position();
        for v in
            [p.translation.x, p.translation.y, p.translation.z, p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w]
        {
            v.to_bits().hash(&mut h);
        }
        let lv = rb.linvel();
        let av = rb.angvel();
        for v in [lv.x, lv.y, lv.z, av.x, av.y, av.z] {
            v.to_bits().hash(&mut h);
        }
    }
    for mb in world.multibody_joints.multibodies() {
        for link in mb.links() {
            for c in link.joint().coords() {
                c.to_bits().hash(&mut h);
            }
        }
    }
    h.finish()
}
