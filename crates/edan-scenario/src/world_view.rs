//! The simulator's room in a recording's 3D view (`/scene`): its walls, and the door leaf
//! at the angle ground truth gives.

use edan_model::{Se3, rot_z};
use edan_runtime::record::TickRecord;
use edan_runtime::viz::{Entity, Solid, WorldView};
use edan_sim::scene::Scene;
use nalgebra::Vector3;

/// What the recorder draws of a scene.
pub struct SceneView {
    walls: Vec<(Se3, [f64; 3])>,
    door: Option<edan_sim::scene::DoorConfig>,
}

impl SceneView {
    /// The view of `scene`.
    pub fn new(scene: &Scene) -> SceneView {
        let walls =
            scene.walls.iter().map(|w| (Se3::new(rot_z(w.yaw), Vector3::new(w.center[0], w.center[1], w.center[2])), w.size)).collect();
        SceneView { walls, door: scene.door.clone() }
    }
}

impl WorldView for SceneView {
    fn entities(&mut self, r: &TickRecord, out: &mut Vec<Entity>) {
        let wall = [0.8, 0.78, 0.72, 0.6];
        let cubes = self.walls.iter().map(|(x, size)| Solid { pose: *x, size: *size, color: wall }).collect();
        out.push(Entity { id: "room".into(), cubes, ..Default::default() });
        if let Some(door) = &self.door {
            let angle = r.truth.map(|g| g.door_angle).unwrap_or(0.0);
            let a0 = door.along[1].atan2(door.along[0]);
            let th = a0 + door.opening_sign * angle;
            let (c, s) = (th.cos(), th.sin());
            let center = Vector3::new(door.hinge[0] + 0.5 * door.width * c, door.hinge[1] + 0.5 * door.width * s, 0.5 * door.height);
            let leaf =
                Solid { pose: Se3::new(rot_z(th), center), size: [door.width, door.thickness, door.height], color: [0.6, 0.4, 0.25, 1.0] };
            out.push(Entity { id: "door".into(), cubes: vec![leaf], ..Default::default() });
        }
    }
}
