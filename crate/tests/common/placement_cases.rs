//! The generated placement cases of issue 17, written once for the test
//! (`crate/tests/placement.rs`) and the bench (`crate/benches/placement_rate.rs`, which
//! includes `crate/tests/common/mod.rs` by `#[path]`): the T-joint, a bracket and an open box at rotations
//! uniform over SO(3) and translations up to 200 mm, scanned by the sample scanner or by
//! parry's ray caster, with 0.05 mm noise and outliers.

use glam::{DAffine3, DMat3, DQuat, DVec3, Vec3};
use weldpath::job::{Click, Config, View};
use weldpath::mesh::Mesh;
use weldpath::plan::{Cad, Scan};
use weldpath::rng::Rng;
use weldpath::sample::{self, ScanNoise, Scanner};

/// A triangular prism: the triangle (y, z) `corners` (counter-clockwise seen from +x) between
/// `x0` and `x1`, outward triangles.
pub fn prism_x(corners: [(f64, f64); 3], x0: f64, x1: f64) -> Mesh {
    let mut positions = Vec::new();
    for x in [x0, x1] {
        for (y, z) in corners {
            positions.push(Vec3::new(x as f32, y as f32, z as f32));
        }
    }
    let triangles = vec![
        [0, 2, 1],
        [3, 4, 5],
        [0, 1, 4],
        [0, 4, 3],
        [1, 2, 5],
        [1, 5, 4],
        [2, 0, 3],
        [2, 3, 5],
    ];
    Mesh {
        positions,
        triangles,
        normals: None,
        faces: None,
    }
}

/// The bracket (CAD frame, mm): a base plate 150 x 100 x 10 (x in ±75, y in ±50, z in
/// [0, 10]), an upright plate 10 thick along its -y edge up to z = 110, and a triangular
/// gusset 8 thick at x = 0 in the corner (legs 50 along y and z).
pub fn bracket() -> Mesh {
    let mut m = super::cuboid_mm(
        DVec3::new(0.0, 0.0, 5.0),
        DVec3::new(75.0, 50.0, 5.0),
        DMat3::IDENTITY,
    );
    m.merge_owned(super::cuboid_mm(
        DVec3::new(0.0, -45.0, 60.0),
        DVec3::new(75.0, 5.0, 50.0),
        DMat3::IDENTITY,
    ));
    m.merge_owned(prism_x(
        [(-40.0, 10.0), (10.0, 10.0), (-40.0, 60.0)],
        -4.0,
        4.0,
    ));
    m
}

/// Clicks (CAD frame) on the base plate's top 10 mm from the upright (a fillet weld's toe line
/// along the inner corner; the corner itself is a sharp concave edge the translation stage
/// cannot fit a surface on), away from the gusset.
pub fn bracket_clicks() -> Vec<Click> {
    [-40.0, -20.0, 20.0, 40.0]
        .iter()
        .map(|&x| {
            let origin = DVec3::new(x, 80.0, 130.0);
            let aim = DVec3::new(x, -30.0, 10.0);
            Click {
                origin: origin.to_array(),
                direction: (aim - origin).normalize().to_array(),
            }
        })
        .collect()
}

/// The open box (CAD frame, mm): a floor 160 x 100 x 8 (x in ±80, y in ±50, z in [0, 8]), two
/// side walls 8 thick along its long edges up to z = 33, an end wall 8 thick at x = -80 up to
/// z = 48, and a partition 6 thick at x in [16, 22] up to z = 38: a channel closed at one end
/// with its second compartment open (no turn maps it onto itself).
pub fn open_box() -> Mesh {
    let cuboid = |min: [f64; 3], max: [f64; 3]| {
        let (min, max) = (DVec3::from_array(min), DVec3::from_array(max));
        super::cuboid_mm(0.5 * (min + max), 0.5 * (max - min), DMat3::IDENTITY)
    };
    let mut m = cuboid([-80.0, -50.0, 0.0], [80.0, 50.0, 8.0]);
    m.merge_owned(cuboid([-80.0, -50.0, 8.0], [80.0, -42.0, 33.0]));
    m.merge_owned(cuboid([-80.0, 42.0, 8.0], [80.0, 50.0, 33.0]));
    m.merge_owned(cuboid([-80.0, -42.0, 8.0], [-72.0, 42.0, 48.0]));
    m.merge_owned(cuboid([16.0, -42.0, 8.0], [22.0, 42.0, 38.0]));
    m
}

/// Clicks (CAD frame) on the box's floor 8 mm from the inner faces that look towards +x
/// (fillet toe lines along the end wall's foot and the partition's open side), aimed from
/// above on the +x side, where the scanner looks from.
pub fn open_box_clicks() -> Vec<Click> {
    [
        (-64.0, -20.0),
        (-64.0, 20.0),
        (30.0, -20.0),
        (30.0, 0.0),
        (30.0, 20.0),
    ]
    .iter()
    .map(|&(x, y)| {
        let aim = DVec3::new(x, y, 8.0);
        let origin = aim + DVec3::new(60.0, 0.0, 190.0);
        Click {
            origin: origin.to_array(),
            direction: (aim - origin).normalize().to_array(),
        }
    })
    .collect()
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Part {
    TJoint,
    Bracket,
    OpenBox,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Model {
    /// weldpath's range-scanner simulator (sample::simulate_scan).
    Sample,
    /// parry3d's ray caster (super::ray_cast_scan).
    Parry,
}

pub fn cad_of(part: Part) -> (Cad, Vec<Click>) {
    match part {
        Part::TJoint => (
            super::sample_cad("t-joint.stl"),
            sample::sample_job(1).job.clicks,
        ),
        Part::Bracket => (
            Cad::from_mesh(bracket(), "bracket.stl", String::new()).unwrap(),
            bracket_clicks(),
        ),
        Part::OpenBox => (
            Cad::from_mesh(open_box(), "open-box.stl", String::new()).unwrap(),
            open_box_clicks(),
        ),
    }
}

/// A rotation uniform over SO(3) (a normalised 4D Gaussian) and a translation of up to 200 mm
/// in a uniform direction.
pub fn random_pose(rng: &mut Rng) -> DAffine3 {
    let q = loop {
        let v = glam::DVec4::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
        if v.length() > 1e-6 {
            let v = v.normalize();
            break DQuat::from_xyzw(v.x, v.y, v.z, v.w);
        }
    };
    let t = rng.unit_vector() * rng.uniform(0.0, 200.0);
    DAffine3::from_rotation_translation(q, t)
}

/// The direction the scanner looks from (towards its eye), as the sample scanner's.
pub fn towards_eye() -> DVec3 {
    DVec3::new(-0.3, 0.55, 0.78).normalize()
}

/// A scan of `part` (robot frame) aimed at `target` from direction `back` (unit, towards the
/// eye) by `model`, with its view; 0.05 mm noise and 0.5 % outliers.
pub fn scan_of(part: &Mesh, target: DVec3, back: DVec3, model: Model, seed: u64) -> (Scan, View) {
    let eye = target + back * 500.0;
    match model {
        Model::Sample => {
            let scanner = Scanner {
                eye,
                target,
                up: back.any_orthonormal_vector(),
                ..sample::sample_scanner()
            };
            let points = super::point_scan(part, &scanner, &ScanNoise::default(), seed);
            let scan = Scan::from_mesh(points, "scan.ply", String::new());
            (scan, scanner.view(100.0, 1500.0))
        }
        Model::Parry => {
            let extent = 110.0;
            let mut points =
                super::ray_cast_scan(&super::trimesh(part), eye, target, extent, 0.8, 0.05, seed);
            // 0.5 % outliers, uniform in the hits' box grown by 10 mm.
            let mut rng = Rng::new(seed ^ 0x07);
            if let Some(b) = weldpath::mesh::Aabb::from_points(points.iter().map(|p| p.as_dvec3()))
            {
                let b = b.expanded(10.0);
                for _ in 0..points.len() / 200 {
                    points.push(
                        DVec3::new(
                            rng.uniform(b.min.x, b.max.x),
                            rng.uniform(b.min.y, b.max.y),
                            rng.uniform(b.min.z, b.max.z),
                        )
                        .as_vec3(),
                    );
                }
            }
            let scan = Scan::from_mesh(Mesh::from_points(points), "scan.xyz", String::new());
            let up = back.any_orthonormal_vector();
            (scan, super::view_at(eye, target, up, 1.3 * extent))
        }
    }
}

/// Every (part, model) pair, in the order the test and the bench run them.
pub const PARTS_MODELS: [(Part, Model); 6] = [
    (Part::TJoint, Model::Sample),
    (Part::TJoint, Model::Parry),
    (Part::Bracket, Model::Sample),
    (Part::Bracket, Model::Parry),
    (Part::OpenBox, Model::Sample),
    (Part::OpenBox, Model::Parry),
];

/// One generated case: the part at a random pose (seeded), its weld points, and its scan.
pub struct Case {
    /// The CAD model (CAD frame).
    pub cad: Cad,
    /// The clicks tagging its weld points (CAD frame).
    pub clicks: Vec<Click>,
    /// The weld points p2 (CAD frame), as tagged under the default settings.
    pub welds_cad: Vec<DVec3>,
    /// Where the part really is.
    pub truth: DAffine3,
    /// The weld points at the truth (robot frame).
    pub truth_welds: Vec<DVec3>,
    /// The scan (robot frame).
    pub scan: Scan,
    /// The scanner's view (robot frame).
    pub view: View,
}

/// The case of `part` scanned by `model` with `seed`: a random pose, the scanner aimed at the
/// weld area from the torch's side (the part's weld-side direction tilted at random by up to
/// about 25°).
pub fn case(part: Part, model: Model, seed: u64) -> Case {
    let config = Config::default();
    let (cad, clicks) = cad_of(part);
    let control = super::tag(&cad, &clicks, &config);
    let welds_cad: Vec<DVec3> = control.iter().map(|c| c.p2).collect();
    let mut rng = Rng::new(seed);
    let truth = random_pose(&mut rng);
    let truth_welds: Vec<DVec3> = welds_cad
        .iter()
        .map(|p| truth.transform_point3(*p))
        .collect();
    let weld_centre = welds_cad.iter().sum::<DVec3>() / welds_cad.len() as f64;
    let side = match part {
        Part::TJoint => towards_eye(),
        Part::Bracket => DVec3::new(0.0, 0.6, 0.8).normalize(),
        Part::OpenBox => DVec3::new(0.45, 0.1, 0.89).normalize(),
    };
    let back = truth.transform_vector3((side + rng.unit_vector() * 0.45).normalize());
    let target = truth.transform_point3(weld_centre);
    let (scan, view) = scan_of(&cad.mesh.transformed(&truth), target, back, model, seed);
    Case {
        cad,
        clicks,
        welds_cad,
        truth,
        truth_welds,
        scan,
        view,
    }
}
