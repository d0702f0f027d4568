//! GUARD's offscreen renderer: synthetic farm scenes with deer drawn with
//! `wgpu` (RGB, depth, instance ids, box labels) for training and evaluating
//! the detector, the dock's ArUco marker for precision landing, and camera
//! frames of twin runs.
//!
//! The camera is the core's [`guard_core::camera::Camera`]: a world point
//! lands on the pixel that `Camera::project` gives, so the renderer, the
//! twin's sensing and the vision post-processing agree. It reads the world;
//! it must never drive the mission or change the twin's state.

pub mod animals;
pub mod aruco;
pub mod dataset;
pub mod deer;
pub mod frame;
mod gpu;
pub mod light;
pub mod mesh;
pub mod scene;

pub use aruco::{Dictionary, Marker};
pub use deer::{Deer, DeerPose};
pub use frame::{DeerLabel, Frame};
pub use gpu::RenderError;
pub use light::{Light, LightKind};
pub use scene::{FarmScene, Style};

use guard_core::camera::{Camera, CameraPose, Intrinsics};
use guard_core::farm::Farm;

/// A farm uploaded for drawing.
pub struct FarmModel {
    scene: FarmScene,
    mesh: gpu::StaticMesh,
}

impl FarmModel {
    /// The scene it was built from.
    pub fn scene(&self) -> &FarmScene {
        &self.scene
    }
}

/// Renders frames of one size.
pub struct Renderer {
    gpu: gpu::Gpu,
    intr: Intrinsics,
    /// Each pixel is the mean of this many by this many samples.
    factor: u32,
}

/// The largest side, pixels, a frame is drawn at, supersampled or not (the
/// read-back buffer of a larger one passes wgpu's 256 MiB limit).
pub const MAX_DRAWN_SIDE_PX: u32 = 4096;

/// `intr` drawn `factor` times wider and higher, the same field of view.
fn scaled(intr: Intrinsics, factor: u32) -> Intrinsics {
    Intrinsics {
        width_px: intr.width_px * factor,
        height_px: intr.height_px * factor,
        hfov_deg: intr.hfov_deg,
    }
}

impl Renderer {
    /// A renderer for frames with these intrinsics, on the first graphics
    /// adapter found (a clear error says how to install one if none is).
    pub fn new(intr: Intrinsics) -> Result<Renderer, RenderError> {
        if !(intr.hfov_deg.is_finite() && intr.hfov_deg > 1.0 && intr.hfov_deg < 170.0) {
            return Err(RenderError::FieldOfView(intr.hfov_deg));
        }
        Ok(Renderer {
            gpu: gpu::Gpu::new(intr.width_px, intr.height_px)?,
            intr,
            factor: 1,
        })
    }

    /// A renderer that draws each frame `factor` times wider and higher and
    /// gives each pixel the mean light of its `factor` x `factor` samples,
    /// as a camera's pixel integrates the light falling on its area: edges
    /// land between pixels where they are, not snapped to whole pixels.
    /// Ids and depth are the block's centre sample's. `factor` 1 is
    /// [`Renderer::new`].
    pub fn supersampled(intr: Intrinsics, factor: u32) -> Result<Renderer, RenderError> {
        let side = intr.width_px.max(intr.height_px).saturating_mul(factor);
        if factor == 0 || side > MAX_DRAWN_SIDE_PX {
            return Err(RenderError::Supersample {
                factor,
                side_px: side,
                max_px: MAX_DRAWN_SIDE_PX,
            });
        }
        let mut r = Renderer::new(scaled(intr, factor))?;
        r.intr = intr;
        r.factor = factor;
        Ok(r)
    }

    /// The adapter's name, e.g. llvmpipe on Mesa's software Vulkan.
    pub fn adapter(&self) -> &str {
        self.gpu.adapter()
    }

    /// The intrinsics frames are rendered with.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intr
    }

    /// Builds and uploads a farm in a style.
    pub fn load_farm(&self, farm: &Farm, style: &Style) -> FarmModel {
        let scene = FarmScene::build(farm, style);
        let mesh = self.gpu.upload(&scene.mesh);
        FarmModel { scene, mesh }
    }

    /// An empty scene (nothing but the background), for baselines.
    pub fn empty_farm(&self) -> FarmModel {
        let scene = FarmScene::empty();
        let mesh = self.gpu.upload(&scene.mesh);
        FarmModel { scene, mesh }
    }

    /// Renders `deer` on `farm` from `pose` in `light`, with labels.
    pub fn render(
        &self,
        farm: &FarmModel,
        deer: &[Deer],
        pose: &CameraPose,
        light: &Light,
    ) -> Result<Frame, RenderError> {
        self.render_with_others(farm, deer, &[], pose, light)
    }

    /// Renders `deer` and the unlabelled `others` (turkeys, dogs, people,
    /// bales...) on `farm` from `pose` in `light`, with the deer's labels.
    pub fn render_with_others(
        &self,
        farm: &FarmModel,
        deer: &[Deer],
        others: &[animals::Other],
        pose: &CameraPose,
        light: &Light,
    ) -> Result<Frame, RenderError> {
        let cam = Camera::new(self.intr, pose);
        let drawn = Camera::new(scaled(self.intr, self.factor), pose);
        let mut other_mesh = mesh::Mesh::new();
        for (i, o) in others.iter().enumerate() {
            other_mesh.append(&o.mesh(i as u32));
        }
        let others_static = self.gpu.upload(&other_mesh);
        let mut deer_mesh = mesh::Mesh::new();
        for (i, d) in deer.iter().enumerate() {
            deer_mesh.append(&d.mesh(i as u32));
        }
        let c = cam.centre().as_vec3().to_array();
        let f = cam.axes().2.as_vec3().to_array();
        let raw = frame::downsample(
            self.gpu.render(
                &[&farm.mesh, &others_static],
                &deer_mesh,
                &drawn,
                light.globals(c, f),
                light.sky(),
            )?,
            self.factor,
        );
        let labels = frame::labels(
            &raw.rgb,
            &raw.ids,
            &raw.ids_alone,
            raw.width,
            deer.len(),
            |i| {
                let d = &deer[i];
                let mid = glam::DVec3::new(d.position_m[0], d.position_m[1], d.height_m() * 0.5);
                mid.distance(cam.centre())
            },
        );
        Ok(Frame {
            width: raw.width,
            height: raw.height,
            rgb: raw.rgb,
            ids: raw.ids,
            depth: raw.depth,
            labels,
        })
    }
}
