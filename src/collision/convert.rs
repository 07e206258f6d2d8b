//! The one place where the project's nalgebra f64 types meet parry3d's glam f32 types:
//! `p_parry = (f32) p`, quaternion `(w, x, y, z)` copied component-wise. Metres, radians.
//! f32 keeps ~1e-7 m over the 2 m workcell, far below every margin used here.

use crate::math::{Pose, Vec3};
use parry3d::math::{Pose as PPose, Rot3 as PRot, Vector as PVec};

/// nalgebra vector → parry vector.
#[inline]
pub(crate) fn vec_to_parry(v: &Vec3) -> PVec {
    PVec::new(v.x as f32, v.y as f32, v.z as f32)
}

/// parry vector → nalgebra vector.
#[inline]
pub(crate) fn vec_from_parry(v: PVec) -> Vec3 {
    Vec3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// nalgebra isometry → parry pose.
#[inline]
pub(crate) fn pose_to_parry(p: &Pose) -> PPose {
    let q = p.rotation;
    PPose::from_parts(
        vec_to_parry(&p.translation.vector),
        PRot::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32),
    )
}

/// parry pose → nalgebra isometry.
#[cfg(test)]
pub(crate) fn pose_from_parry(p: &PPose) -> Pose {
    let r = p.rotation;
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        r.w as f64, r.x as f64, r.y as f64, r.z as f64,
    ));
    Pose::from_parts(nalgebra::Translation3::from(vec_from_parry(p.translation)), q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_roundtrip_and_action_agree() {
        let p = Pose::from_parts(
            nalgebra::Translation3::new(-0.6, 0.25, 0.7),
            nalgebra::UnitQuaternion::from_euler_angles(0.3, -1.1, 2.4),
        );
        let pp = pose_to_parry(&p);
        let back = pose_from_parry(&pp);
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-6);
        // the same point maps to the same place in both libraries
        let x = Vec3::new(0.1, -0.2, 0.05);
        let a = p * nalgebra::Point3::from(x);
        let b = vec_from_parry(pp * vec_to_parry(&x));
        assert!((a.coords - b).norm() < 1e-6, "{a} vs {b}");
    }
}
