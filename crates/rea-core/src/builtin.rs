//! The paper's full-body model (Remy & Thelen 2009, sec. 2.8 and Table 1): 12 segments,
//! 27 generalized coordinates, 38 weighted markers, scaled to a subject's height and mass.
//!
//! # Segments (12)
//! OpenSim gait-model body names: `pelvis`, `femur_r`, `tibia_r`, `calcn_r` (the whole foot, one
//! segment), the same `_l`, `torso` (trunk above the lumbar joint lumped with head and neck),
//! `humerus_r`, `radius_r` (forearm **and hand** lumped into one segment), the same `_l`.
//!
//! Frames: X anterior, Y superior, Z to the right (OpenSim); at the default pose (all
//! coordinates 0 except `pelvis_ty`) every segment frame is parallel to the world frame.
//! - `pelvis`: origin at the midpoint of the hip joint centres (de Leva's "MIDH"; OpenSim puts
//!   it at the sacrum instead). Hip joint centres at `(0, 0, ±hip_half_width)`; lumbar joint at
//!   `(0, L_lower_trunk, 0)` (the omphalion level, where de Leva's lower trunk ends; OpenSim's
//!   gait2354 lumbar joint is 0.148 m above its hip centres too, but 3 cm posterior: the
//!   horizontal offset is neglected here).
//! - `femur`: origin at the hip centre, knee at `(0, -L_thigh, 0)`.
//! - `tibia`: origin at the knee centre, ankle at `(0, -L_shank, 0)`.
//! - `calcn`: origin at the ankle centre; the sole is the plane `y = -ankle_height`, the heel at
//!   `x = -0.25 L_foot`, the toe tip at `x = +0.75 L_foot` (the ankle lies at a quarter of the
//!   foot length from the heel; an estimate matching OpenSim gait2354's foot geometry).
//! - `torso`: origin at the lumbar joint; shoulder centres at `(0, y_shoulder, ±shoulder_half_width)`.
//! - `humerus`: origin at the shoulder centre, elbow at `(0, -L_upper_arm, 0)`.
//! - `radius`: origin at the elbow centre, wrist at `(0, -L_forearm, 0)`, anatomical position
//!   (palm forward) at zero elbow flexion.
//!
//! # Coordinates (27, OpenSim names, this order)
//! `pelvis_tilt, pelvis_list, pelvis_rotation, pelvis_tx, pelvis_ty, pelvis_tz` (ground to
//! pelvis: translations along world X, Y, Z, then body-fixed rotations Z, X, Y as in the
//! paper's Table 1), `hip_flexion_r, hip_adduction_r, hip_rotation_r, knee_angle_r,
//! ankle_angle_r`, the same `_l`, `lumbar_extension, lumbar_bending, lumbar_rotation`,
//! `arm_flex_r, arm_add_r, arm_rot_r, elbow_flex_r`, the same `_l`.
//!
//! Axes and signs follow OpenSim's gait2354/gait2392 and full-body models: hips, lumbar joint
//! and shoulders are body-fixed Z-X-Y (flexion/extension about Z, adduction/bending about X,
//! rotation about Y); the left side uses axes `(-1,0,0)` and `(0,-1,0)` for adduction and
//! rotation so that a positive value means the same anatomically on both sides (adduction,
//! internal rotation). Knees, ankles and elbows are hinges about Z: positive hip and shoulder
//! flexion move the limb forward, `knee_angle` is **negative** in flexion (as in OpenSim),
//! positive `ankle_angle` is dorsiflexion, positive `elbow_flex` is flexion. Simplifications
//! against OpenSim: the knee is a pure hinge (no translation splines), the ankle and elbow axes
//! are exactly Z (OpenSim's are oblique), no subtalar or toe joints.
//!
//! Defaults are 0 except `pelvis_ty` = [`Geometry::standing_pelvis_height`], which puts both
//! soles on the floor `y = 0`. Ranges (degrees; IK may clamp to them), from OpenSim's
//! gait2392 (legs) and full-body (Hamner et al. 2010; arms) models as recalled, not checked
//! against the files: pelvis rotations ±90, hip flexion −30..120, adduction −50..30, rotation
//! −40..40, knee −120..10 (as gait2354 in `/work/shared/data`), ankle −40..30, lumbar ±90 each
//! (as gait2354), shoulder flexion −90..90, adduction −120..90, rotation −90..90, elbow 0..150.
//! Pelvis translations: `tx` ±100 m (a walkway, not OpenSim's ±5 m), `ty` −1..3 m, `tz` ±10 m.
//!
//! # Body-segment parameters
//! de Leva P. (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
//! *J. Biomech.* 29(9):1223–1230, **Table 4, male** ([`DE_LEVA_MALE`]): mass fractions, segment
//! lengths at the reference stature 1.741 m, longitudinal COM position as a fraction of the
//! length from the stated origin landmark, radii of gyration about the sagittal (X here:
//! antero-posterior), transverse (Z: medio-lateral) and longitudinal (Y) axes as fractions of
//! the length. Lengths scale with `height / 1.741`; inertias are `m (r L)²`, principal along
//! the segment axes. Landmarks: head VERT (vertex) → GONI (mid-gonion); upper trunk SUPR
//! (suprasternale) → XYPH (xiphion); middle trunk XYPH → OMPH (omphalion); lower trunk OMPH →
//! MIDH (mid hip joint centres); upper arm SJC → EJC; forearm EJC → WJC; hand WJC → MET3;
//! thigh HJC → KJC; shank KJC → LMAL (lateral malleolus: the ankle centre is put there); foot
//! HEEL → TTIP (toe tip; COM measured from the heel).
//!
//! Lumping (exact, parallel-axis theorem, all parts on the segment's Y axis so the result stays
//! principal): `pelvis` = lower trunk; `torso` = middle trunk + upper trunk + head; `radius` =
//! forearm + hand. The published male fractions sum to exactly 100.00 % (tested), so no
//! renormalisation is needed. Vertical stack: the head is placed so that the vertex is at
//! `height` (de Leva's lengths sum to slightly more than stature; the 8 cm left between SUPR
//! and GONI is the neck, whose mass the head row includes). The foot COM is put half-way
//! between sole and ankle height (de Leva gives only its position along heel–toe).
//!
//! Proportions not in de Leva, from Drillis & Contini as drawn in Winter D.A. (2009)
//! *Biomechanics and Motor Control of Human Movement*, 4th ed., Fig. 4.1: ankle height
//! 0.039 H; shoulder centre 0.800 H above the floor (0.018 H below Drillis–Contini's 0.818 H
//! shoulder height, so that de Leva's arm lengths put elbow and wrist at Drillis–Contini's
//! 0.630 H and 0.485 H within 1.5 cm). From OpenSim: hip centres ±0.0835 m at gait2354's 1.80 m
//! stature (±0.0464 H); shoulder centres ±0.17 m at the full-body model's 1.80 m (±0.095 H).
//!
//! # Markers (38)
//! Names of the OpenSim gait2354 marker set and its `subject01` trials where a counterpart
//! exists; locations are placed on the landmarks of this model (not copied from gait2354's
//! frames). Weights as the paper's Fig. 2 / sec. 2.8: **5** for the anatomical pelvis and
//! lower-limb markers, **1** for thigh and shank tracking markers, torso and arms.
//!
//! | segment | markers (weight) |
//! |---|---|
//! | pelvis | `R.ASIS`, `L.ASIS`, `V.Sacral` (5) |
//! | femur_r / femur_l | `R.Thigh.Upper`, `R.Thigh.Front`, `R.Thigh.Rear` (1); `R.Knee.Lat`, `R.Knee.Med` (5) |
//! | tibia_r / tibia_l | `R.Shank.Upper`, `R.Shank.Front`, `R.Shank.Rear` (1); `R.Ankle.Lat`, `R.Ankle.Med` (5) |
//! | calcn_r / calcn_l | `R.Heel`, `R.Toe.Tip` (5) |
//! | torso | `Sternum`, `R.Acromium`, `L.Acromium` (1) |
//! | humerus_r / humerus_l | `R.Bicep`, `R.Elbow` (1) |
//! | radius_r / radius_l | `R.Wrist.Lat`, `R.Wrist.Med` (1) |
//!
//! (`L.` markers likewise: 3 + 2 × 12 + 3 + 2 × 4 = 38; 15 of weight 5, 23 of weight 1.)

use crate::error::{Error, Result};
use crate::function::Function;
use crate::model::{
    AxisKind, CoordinateId, CoordinateKind, CoordinateSpec, JointKind, JointSpec, Model,
    ModelBuilder, SegmentId, SegmentSpec, TransformAxis,
};
use crate::spatial::{Mat3, Transform, Vec3};

/// Stature of de Leva's male reference subject, m (Table 4).
pub const REFERENCE_STATURE: f64 = 1.741;

/// One row of de Leva (1996) Table 4.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeLevaSegment {
    pub name: &'static str,
    /// Origin and other endpoint landmarks.
    pub origin: &'static str,
    pub other: &'static str,
    /// Segment length at the reference stature, m.
    pub length: f64,
    /// Fraction of total body mass.
    pub mass_fraction: f64,
    /// COM distance from the origin landmark, fraction of the length.
    pub com_fraction: f64,
    /// Radii of gyration about the sagittal, transverse and longitudinal axes, fraction of the
    /// length.
    pub radii: [f64; 3],
}

const fn row(
    name: &'static str,
    origin: &'static str,
    other: &'static str,
    length_mm: f64,
    mass_pct: f64,
    com_pct: f64,
    radii_pct: [f64; 3],
) -> DeLevaSegment {
    DeLevaSegment {
        name,
        origin,
        other,
        length: length_mm / 1000.0,
        mass_fraction: mass_pct / 100.0,
        com_fraction: com_pct / 100.0,
        radii: [
            radii_pct[0] / 100.0,
            radii_pct[1] / 100.0,
            radii_pct[2] / 100.0,
        ],
    }
}

/// de Leva (1996) Table 4, male: the rows this model uses (limb rows count once; the model
/// has two of each).
pub const DE_LEVA_MALE: [DeLevaSegment; 10] = [
    row(
        "head",
        "VERT",
        "GONI",
        203.3,
        6.94,
        59.76,
        [36.2, 37.6, 31.2],
    ),
    row(
        "upper_trunk",
        "SUPR",
        "XYPH",
        170.7,
        15.96,
        29.99,
        [71.6, 45.4, 65.9],
    ),
    row(
        "middle_trunk",
        "XYPH",
        "OMPH",
        215.5,
        16.33,
        45.02,
        [48.2, 38.3, 46.8],
    ),
    row(
        "lower_trunk",
        "OMPH",
        "MIDH",
        145.7,
        11.17,
        61.15,
        [61.5, 55.1, 58.7],
    ),
    row(
        "upper_arm",
        "SJC",
        "EJC",
        281.7,
        2.71,
        57.72,
        [28.5, 26.9, 15.8],
    ),
    row(
        "forearm",
        "EJC",
        "WJC",
        268.9,
        1.62,
        45.74,
        [27.6, 26.5, 12.1],
    ),
    row("hand", "WJC", "MET3", 86.2, 0.61, 79.00, [62.8, 51.3, 40.1]),
    row(
        "thigh",
        "HJC",
        "KJC",
        422.2,
        14.16,
        40.95,
        [32.9, 32.9, 14.9],
    ),
    row(
        "shank",
        "KJC",
        "LMAL",
        434.0,
        4.33,
        44.59,
        [25.5, 24.9, 10.3],
    ),
    row(
        "foot",
        "HEEL",
        "TTIP",
        258.1,
        1.37,
        44.15,
        [25.7, 24.5, 12.4],
    ),
];

const HEAD: usize = 0;
const UPPER_TRUNK: usize = 1;
const MIDDLE_TRUNK: usize = 2;
const LOWER_TRUNK: usize = 3;
const UPPER_ARM: usize = 4;
const FOREARM: usize = 5;
const HAND: usize = 6;
const THIGH: usize = 7;
const SHANK: usize = 8;
const FOOT: usize = 9;

/// Sum of the mass fractions of the whole body (unpaired rows once, limb rows twice).
pub fn de_leva_total_mass_fraction() -> f64 {
    DE_LEVA_MALE
        .iter()
        .enumerate()
        .map(|(k, r)| {
            if k <= LOWER_TRUNK {
                r.mass_fraction
            } else {
                2.0 * r.mass_fraction
            }
        })
        .sum()
}

/// Lengths and landmark positions of the model for one stature (all in m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry {
    pub height: f64,
    /// `height / REFERENCE_STATURE`.
    pub scale: f64,
    pub head: f64,
    pub upper_trunk: f64,
    pub middle_trunk: f64,
    pub lower_trunk: f64,
    pub upper_arm: f64,
    pub forearm: f64,
    pub hand: f64,
    pub thigh: f64,
    pub shank: f64,
    pub foot: f64,
    /// Ankle centre above the sole (0.039 H).
    pub ankle_height: f64,
    /// Hip centre to the pelvis origin, laterally.
    pub hip_half_width: f64,
    /// Shoulder centre to the mid-sagittal plane.
    pub shoulder_half_width: f64,
    /// Shoulder centre above the floor when standing (0.800 H).
    pub shoulder_height: f64,
    /// Heel (x < 0) and toe tip (x > 0) in the foot frame, along X.
    pub heel_x: f64,
    pub toe_x: f64,
}

impl Geometry {
    /// The geometry for stature `height` (m; not checked here).
    pub fn new(height: f64) -> Self {
        let s = height / REFERENCE_STATURE;
        let l = |k: usize| DE_LEVA_MALE[k].length * s;
        let foot = l(FOOT);
        Self {
            height,
            scale: s,
            head: l(HEAD),
            upper_trunk: l(UPPER_TRUNK),
            middle_trunk: l(MIDDLE_TRUNK),
            lower_trunk: l(LOWER_TRUNK),
            upper_arm: l(UPPER_ARM),
            forearm: l(FOREARM),
            hand: l(HAND),
            thigh: l(THIGH),
            shank: l(SHANK),
            foot,
            ankle_height: 0.039 * height,
            hip_half_width: 0.0835 / 1.80 * height,
            shoulder_half_width: 0.095 * height,
            shoulder_height: 0.800 * height,
            heel_x: -0.25 * foot,
            toe_x: 0.75 * foot,
        }
    }

    /// Height of the hip centres (pelvis origin) above the floor when standing with every
    /// joint at zero: the default `pelvis_ty`.
    pub fn standing_pelvis_height(&self) -> f64 {
        self.ankle_height + self.shank + self.thigh
    }

    /// Height of the lumbar joint (torso origin) above the floor when standing.
    pub fn standing_lumbar_height(&self) -> f64 {
        self.standing_pelvis_height() + self.lower_trunk
    }
}

/// Principal inertia about the COM for a de Leva row: `diag(m (r_sag L)², m (r_long L)²,
/// m (r_trans L)²)` in (X, Y, Z) = (sagittal, longitudinal, transverse).
fn row_inertia(r: &DeLevaSegment, mass: f64, length: f64) -> Mat3 {
    let i = |k: usize| mass * (r.radii[k] * length).powi(2);
    Mat3::from_diagonal(&Vec3::new(i(0), i(2), i(1)))
}

/// A point mass with its own central inertia, for lumping.
#[derive(Clone, Copy)]
struct Part {
    mass: f64,
    com: Vec3,
    inertia: Mat3,
}

/// Combines parts exactly: total mass, combined COM, inertia about the combined COM
/// (parallel-axis theorem `I + m (|d|² E − d dᵀ)`).
fn lump(parts: &[Part]) -> (f64, Vec3, Mat3) {
    let m: f64 = parts.iter().map(|p| p.mass).sum();
    let c = parts.iter().map(|p| p.com * p.mass).sum::<Vec3>() / m;
    let mut i = Mat3::zeros();
    for p in parts {
        let d = p.com - c;
        i += p.inertia + (Mat3::identity() * d.norm_squared() - d * d.transpose()) * p.mass;
    }
    (m, c, i)
}

fn deg(v: f64) -> f64 {
    v.to_radians()
}

fn rot(name: &str, range_deg: [f64; 2]) -> CoordinateSpec {
    CoordinateSpec {
        range: [deg(range_deg[0]), deg(range_deg[1])],
        ..CoordinateSpec::new(name, CoordinateKind::Rotational)
    }
}

fn axis(kind: AxisKind, v: [f64; 3], c: crate::model::CoordinateId) -> TransformAxis {
    TransformAxis {
        kind,
        axis: Vec3::from(v),
        coordinate: Some(c),
        function: Function::Identity,
    }
}

/// Body height of the built-in default subject, m: the subject of `rea demo`, whose
/// synthetic trial `rea run`, `rea model` and `rea.Model.builtin()` must match by default
/// (a run on the demo's files with another default body is a model error: 1.70 m / 70 kg
/// against the demo's 1.75 m / 72 kg left REA 459 mm off the markers, issue 12 symptom 1).
/// (rea's choice, near de Leva's male reference stature of 1.741 m.)
pub const DEFAULT_HEIGHT: f64 = 1.75;
/// Body mass of the built-in default subject, kg (see [`DEFAULT_HEIGHT`]).
pub const DEFAULT_MASS: f64 = 72.0;

/// Builds the 12-segment, 27-coordinate, 38-marker full-body model for a subject of `height`
/// (m, 0.5–2.5) and `mass` (kg, 10–300). See the module docs for every value and its source.
///
/// Checked (tests/rust/builtin.rs): mass fractions sum to 1, total mass, names and order,
/// marker weights, feet on the floor at the default pose, left/right mirror symmetry.
pub fn full_body(height: f64, mass: f64) -> Result<Model> {
    check_subject(height, mass)?;
    let g = Geometry::new(height);
    let mut b = ModelBuilder::new("rea_full_body");
    let segments = add_segments(&mut b, &g, mass);
    let coordinates = add_coordinates(&mut b, &g);
    add_joints(&mut b, &g, &segments, &coordinates);
    add_markers(&mut b, &g, &segments);
    b.build()
}

/// Refuses a height outside 0.5–2.5 m or a mass outside 10–300 kg (or not finite).
fn check_subject(height: f64, mass: f64) -> Result<()> {
    if !(height.is_finite() && (0.5..=2.5).contains(&height)) {
        return Err(Error::invalid(
            "full-body model height",
            "a standing height in metres between 0.5 and 2.5 (e.g. 1.75)",
            height,
        ));
    }
    if !(mass.is_finite() && (10.0..=300.0).contains(&mass)) {
        return Err(Error::invalid(
            "full-body model mass",
            "a body mass in kilograms between 10 and 300 (e.g. 70)",
            mass,
        ));
    }
    Ok(())
}

/// The segments of the built-in model, as added by [`add_segments`].
struct Segments {
    pelvis: SegmentId,
    /// femur, tibia, calcn.
    leg_r: [SegmentId; 3],
    leg_l: [SegmentId; 3],
    torso: SegmentId,
    /// humerus, radius.
    arm_r: [SegmentId; 2],
    arm_l: [SegmentId; 2],
}

/// The coordinates of the built-in model, as added by [`add_coordinates`].
struct Coordinates {
    /// tilt, list, rotation, tx, ty, tz.
    pelvis: [CoordinateId; 6],
    /// hip flexion, adduction, rotation, knee, ankle.
    leg_r: [CoordinateId; 5],
    leg_l: [CoordinateId; 5],
    /// extension, bending, rotation.
    lumbar: [CoordinateId; 3],
    /// arm flexion, adduction, rotation, elbow flexion.
    arm_r: [CoordinateId; 4],
    arm_l: [CoordinateId; 4],
}

/// The de Leva parts of the built-in segments (one leg's and one arm's; both sides share
/// them), in each segment's frame.
struct SegmentParts {
    /// Lower trunk.
    pelvis: Part,
    /// Middle trunk, upper trunk, head.
    torso: [Part; 3],
    upper_arm: Part,
    /// Forearm, hand.
    forearm: [Part; 2],
    thigh: Part,
    shank: Part,
    foot: Part,
}

/// De Leva's (1996) parts of every segment for a body of `mass` kg with the lengths of `g`,
/// each COM on the segment's long axis (the foot's along X, heel to toe).
fn segment_parts(g: &Geometry, mass: f64) -> SegmentParts {
    let rows = &DE_LEVA_MALE;
    let seg_mass = |k: usize| rows[k].mass_fraction * mass;
    let part = |k: usize, com_y: f64, length: f64| Part {
        mass: seg_mass(k),
        com: Vec3::new(0.0, com_y, 0.0),
        inertia: row_inertia(&rows[k], seg_mass(k), length),
    };
    // Pelvis = lower trunk, from OMPH (y = L) down to MIDH (origin).
    let lt = rows[LOWER_TRUNK];
    let pelvis = part(
        LOWER_TRUNK,
        g.lower_trunk * (1.0 - lt.com_fraction),
        g.lower_trunk,
    );
    // Torso (origin at OMPH): middle trunk XYPH (y = L_mt) -> OMPH (0); upper trunk SUPR ->
    // XYPH; head VERT (at stature) -> GONI.
    let y_xyph = g.middle_trunk;
    let y_supr = y_xyph + g.upper_trunk;
    let y_vert = g.height - g.standing_lumbar_height();
    let torso = [
        part(
            MIDDLE_TRUNK,
            y_xyph - rows[MIDDLE_TRUNK].com_fraction * g.middle_trunk,
            g.middle_trunk,
        ),
        part(
            UPPER_TRUNK,
            y_supr - rows[UPPER_TRUNK].com_fraction * g.upper_trunk,
            g.upper_trunk,
        ),
        part(HEAD, y_vert - rows[HEAD].com_fraction * g.head, g.head),
    ];
    let upper_arm = part(
        UPPER_ARM,
        -rows[UPPER_ARM].com_fraction * g.upper_arm,
        g.upper_arm,
    );
    let forearm = [
        part(FOREARM, -rows[FOREARM].com_fraction * g.forearm, g.forearm),
        part(
            HAND,
            -(g.forearm + rows[HAND].com_fraction * g.hand),
            g.hand,
        ),
    ];
    let thigh = part(THIGH, -rows[THIGH].com_fraction * g.thigh, g.thigh);
    let shank = part(SHANK, -rows[SHANK].com_fraction * g.shank, g.shank);
    SegmentParts {
        pelvis,
        torso,
        upper_arm,
        forearm,
        thigh,
        shank,
        foot: foot_part(g, seg_mass(FOOT)),
    }
}

/// The foot of `foot_mass` kg: longitudinal axis X (heel -> toe); de Leva's radii: sagittal
/// row -> Z (flexion axis), transverse row -> Y, longitudinal row -> X.
fn foot_part(g: &Geometry, foot_mass: f64) -> Part {
    let foot_row = DE_LEVA_MALE[FOOT];
    let fi = |k: usize| foot_mass * (foot_row.radii[k] * g.foot).powi(2);
    Part {
        mass: foot_mass,
        com: Vec3::new(
            g.heel_x + foot_row.com_fraction * g.foot,
            -0.5 * g.ankle_height,
            0.0,
        ),
        inertia: Mat3::from_diagonal(&Vec3::new(fi(2), fi(1), fi(0))),
    }
}

/// Adds the 12 segments (OpenSim order: pelvis, right leg, left leg, torso, right arm, left
/// arm) with de Leva's inertial parameters for a body of `mass` kg, lumped where a segment
/// holds several of de Leva's (torso: middle + upper trunk + head; radius: forearm + hand).
fn add_segments(b: &mut ModelBuilder, g: &Geometry, mass: f64) -> Segments {
    let p = segment_parts(g, mass);
    let spec = |name: &str, parts: &[Part]| {
        let (m, c, i) = lump(parts);
        SegmentSpec {
            name: name.to_string(),
            mass: m,
            com: c,
            inertia: i,
        }
    };
    let pelvis = b.add_segment(spec("pelvis", &[p.pelvis]));
    let leg = |b: &mut ModelBuilder, side: &str| -> [SegmentId; 3] {
        [
            b.add_segment(spec(&format!("femur_{side}"), &[p.thigh])),
            b.add_segment(spec(&format!("tibia_{side}"), &[p.shank])),
            b.add_segment(spec(&format!("calcn_{side}"), &[p.foot])),
        ]
    };
    let leg_r = leg(b, "r");
    let leg_l = leg(b, "l");
    let torso = b.add_segment(spec("torso", &p.torso));
    let arm = |b: &mut ModelBuilder, side: &str| -> [SegmentId; 2] {
        [
            b.add_segment(spec(&format!("humerus_{side}"), &[p.upper_arm])),
            b.add_segment(spec(&format!("radius_{side}"), &p.forearm)),
        ]
    };
    let arm_r = arm(b, "r");
    let arm_l = arm(b, "l");
    Segments {
        pelvis,
        leg_r,
        leg_l,
        torso,
        arm_r,
        arm_l,
    }
}

/// Adds the 27 coordinates in OpenSim's order with their ranges (the pelvis height's
/// default stands the model on the floor).
fn add_coordinates(b: &mut ModelBuilder, g: &Geometry) -> Coordinates {
    let mut c = |spec: CoordinateSpec| b.add_coordinate(spec);
    let tilt = c(rot("pelvis_tilt", [-90.0, 90.0]));
    let list = c(rot("pelvis_list", [-90.0, 90.0]));
    let prot = c(rot("pelvis_rotation", [-90.0, 90.0]));
    let trans = |name: &str, range: [f64; 2], default: f64| CoordinateSpec {
        range,
        default,
        ..CoordinateSpec::new(name, CoordinateKind::Translational)
    };
    let tx = c(trans("pelvis_tx", [-100.0, 100.0], 0.0));
    let ty = c(trans("pelvis_ty", [-1.0, 3.0], g.standing_pelvis_height()));
    let tz = c(trans("pelvis_tz", [-10.0, 10.0], 0.0));
    let mut leg_coords = |side: &str| {
        [
            c(rot(&format!("hip_flexion_{side}"), [-30.0, 120.0])),
            c(rot(&format!("hip_adduction_{side}"), [-50.0, 30.0])),
            c(rot(&format!("hip_rotation_{side}"), [-40.0, 40.0])),
            c(rot(&format!("knee_angle_{side}"), [-120.0, 10.0])),
            c(rot(&format!("ankle_angle_{side}"), [-40.0, 30.0])),
        ]
    };
    let leg_r = leg_coords("r");
    let leg_l = leg_coords("l");
    let lumbar = [
        c(rot("lumbar_extension", [-90.0, 90.0])),
        c(rot("lumbar_bending", [-90.0, 90.0])),
        c(rot("lumbar_rotation", [-90.0, 90.0])),
    ];
    let mut arm_coords = |side: &str| {
        [
            c(rot(&format!("arm_flex_{side}"), [-90.0, 90.0])),
            c(rot(&format!("arm_add_{side}"), [-120.0, 90.0])),
            c(rot(&format!("arm_rot_{side}"), [-90.0, 90.0])),
            c(rot(&format!("elbow_flex_{side}"), [0.0, 150.0])),
        ]
    };
    let arm_r = arm_coords("r");
    let arm_l = arm_coords("l");
    Coordinates {
        pelvis: [tilt, list, prot, tx, ty, tz],
        leg_r,
        leg_l,
        lumbar,
        arm_r,
        arm_l,
    }
}

/// Height of the shoulder joint centres in the torso frame, m.
fn shoulder_y(g: &Geometry) -> f64 {
    g.shoulder_height - g.standing_lumbar_height()
}

/// A joint at `location` in the parent's frame (child frame at the joint), revolute for one
/// axis, custom otherwise.
fn joint_spec(
    name: &str,
    (parent, child): (Option<SegmentId>, SegmentId),
    location: [f64; 3],
    axes: Vec<TransformAxis>,
) -> JointSpec {
    JointSpec {
        name: name.to_string(),
        kind: if axes.len() == 1 {
            JointKind::Revolute
        } else {
            JointKind::Custom
        },
        parent,
        child,
        parent_from_joint: Transform::from_translation(Vec3::from(location)),
        child_from_joint: Transform::identity(),
        axes,
    }
}

/// Body-fixed Z-X-Y rotations about `cs`, with the X and Y axes mirrored (`sign = -1`) on
/// the left.
fn zxy_axes(cs: [CoordinateId; 3], sign: f64) -> Vec<TransformAxis> {
    use AxisKind::Rotation as R;
    vec![
        axis(R, [0.0, 0.0, 1.0], cs[0]),
        axis(R, [sign, 0.0, 0.0], cs[1]),
        axis(R, [0.0, sign, 0.0], cs[2]),
    ]
}

/// One rotation about Z (knees, ankles, elbows).
fn z_axis(c: CoordinateId) -> Vec<TransformAxis> {
    vec![axis(AxisKind::Rotation, [0.0, 0.0, 1.0], c)]
}

/// The free pelvis joint: translations X, Y, Z, then body-fixed Z-X-Y rotations.
fn pelvis_joint(s: &Segments, c: &Coordinates) -> JointSpec {
    use AxisKind::{Rotation as R, Translation as T};
    let [tilt, list, prot, tx, ty, tz] = c.pelvis;
    joint_spec(
        "ground_pelvis",
        (None, s.pelvis),
        [0.0; 3],
        vec![
            axis(T, [1.0, 0.0, 0.0], tx),
            axis(T, [0.0, 1.0, 0.0], ty),
            axis(T, [0.0, 0.0, 1.0], tz),
            axis(R, [0.0, 0.0, 1.0], tilt),
            axis(R, [1.0, 0.0, 0.0], list),
            axis(R, [0.0, 1.0, 0.0], prot),
        ],
    )
}

/// Adds the 11 joints: the free pelvis (translations, then body-fixed Z-X-Y rotations),
/// Z-X-Y hips, back and shoulders (X and Y mirrored on the left), revolute knees, ankles
/// and elbows about Z.
fn add_joints(b: &mut ModelBuilder, g: &Geometry, s: &Segments, c: &Coordinates) {
    let mut joints = vec![pelvis_joint(s, c)];
    for (side, z, segs, cs) in [("r", 1.0, s.leg_r, c.leg_r), ("l", -1.0, s.leg_l, c.leg_l)] {
        joints.push(joint_spec(
            &format!("hip_{side}"),
            (Some(s.pelvis), segs[0]),
            [0.0, 0.0, z * g.hip_half_width],
            zxy_axes([cs[0], cs[1], cs[2]], z),
        ));
        joints.push(joint_spec(
            &format!("knee_{side}"),
            (Some(segs[0]), segs[1]),
            [0.0, -g.thigh, 0.0],
            z_axis(cs[3]),
        ));
        joints.push(joint_spec(
            &format!("ankle_{side}"),
            (Some(segs[1]), segs[2]),
            [0.0, -g.shank, 0.0],
            z_axis(cs[4]),
        ));
    }
    joints.push(joint_spec(
        "back",
        (Some(s.pelvis), s.torso),
        [0.0, g.lower_trunk, 0.0],
        zxy_axes(c.lumbar, 1.0),
    ));
    let y_shoulder = shoulder_y(g);
    for (side, z, segs, cs) in [("r", 1.0, s.arm_r, c.arm_r), ("l", -1.0, s.arm_l, c.arm_l)] {
        joints.push(joint_spec(
            &format!("shoulder_{side}"),
            (Some(s.torso), segs[0]),
            [0.0, y_shoulder, z * g.shoulder_half_width],
            zxy_axes([cs[0], cs[1], cs[2]], z),
        ));
        joints.push(joint_spec(
            &format!("elbow_{side}"),
            (Some(segs[0]), segs[1]),
            [0.0, -g.upper_arm, 0.0],
            z_axis(cs[3]),
        ));
    }
    for j in joints {
        b.add_joint(j);
    }
}

/// Adds the 38 markers with the paper's weights (5 on bony landmarks of pelvis, knees,
/// ankles and feet, 1 elsewhere). Locations in the segment frames, metres; `g.scale`
/// scales skin offsets with stature. Right side given, left mirrored (z -> -z).
fn add_markers(b: &mut ModelBuilder, g: &Geometry, segments: &Segments) {
    let s = g.scale;
    let pelvis_markers: [(&str, [f64; 3]); 3] = [
        ("R.ASIS", [0.09 * s, 0.09 * s, 0.125 * s]),
        ("L.ASIS", [0.09 * s, 0.09 * s, -0.125 * s]),
        ("V.Sacral", [-0.09 * s, 0.10 * s, 0.0]),
    ];
    for (n, p) in pelvis_markers {
        b.add_marker(n, segments.pelvis, Vec3::from(p), 5.0);
    }
    for (prefix, z, segs) in [("R", 1.0, segments.leg_r), ("L", -1.0, segments.leg_l)] {
        for (k, n, p, w) in leg_markers(g) {
            add_mirrored(b, (prefix, n), segs[k], (p, z), w);
        }
    }
    add_torso_markers(b, g, segments.torso);
    for (prefix, z, segs) in [("R", 1.0, segments.arm_r), ("L", -1.0, segments.arm_l)] {
        let arm_markers: [(usize, &str, [f64; 3]); 4] = [
            (0, "Bicep", [0.02 * s, -0.5 * g.upper_arm, 0.045 * s]),
            (0, "Elbow", [0.0, -g.upper_arm, 0.04 * s]),
            (1, "Wrist.Lat", [0.0, -g.forearm, 0.035 * s]),
            (1, "Wrist.Med", [0.0, -g.forearm, -0.035 * s]),
        ];
        for (k, n, p) in arm_markers {
            add_mirrored(b, (prefix, n), segs[k], (p, z), 1.0);
        }
    }
}

/// Adds marker `prefix.name` on `segment` at the right side's location `p` with its z
/// multiplied by `z` (-1 mirrors it to the left).
fn add_mirrored(
    b: &mut ModelBuilder,
    (prefix, name): (&str, &str),
    segment: SegmentId,
    (p, z): ([f64; 3], f64),
    weight: f64,
) {
    b.add_marker(
        &format!("{prefix}.{name}"),
        segment,
        Vec3::new(p[0], p[1], z * p[2]),
        weight,
    );
}

/// The 12 markers of the right leg: (segment of the leg: 0 femur, 1 tibia, 2 calcaneus,
/// name, location, weight).
fn leg_markers(g: &Geometry) -> [(usize, &'static str, [f64; 3], f64); 12] {
    let s = g.scale;
    let sole = -g.ankle_height;
    [
        (
            0,
            "Thigh.Upper",
            [0.02 * s, -0.45 * g.thigh, 0.075 * s],
            1.0,
        ),
        (0, "Thigh.Front", [0.08 * s, -0.60 * g.thigh, 0.01 * s], 1.0),
        (
            0,
            "Thigh.Rear",
            [-0.02 * s, -0.75 * g.thigh, 0.065 * s],
            1.0,
        ),
        (0, "Knee.Lat", [0.0, -g.thigh + 0.015 * s, 0.05 * s], 5.0),
        (0, "Knee.Med", [0.0, -g.thigh + 0.015 * s, -0.05 * s], 5.0),
        (
            1,
            "Shank.Upper",
            [0.005 * s, -0.20 * g.shank, 0.055 * s],
            1.0,
        ),
        (1, "Shank.Front", [0.045 * s, -0.45 * g.shank, 0.0], 1.0),
        (
            1,
            "Shank.Rear",
            [-0.02 * s, -0.65 * g.shank, 0.045 * s],
            1.0,
        ),
        (1, "Ankle.Lat", [-0.005 * s, -g.shank, 0.045 * s], 5.0),
        (
            1,
            "Ankle.Med",
            [0.005 * s, -g.shank + 0.012 * s, -0.04 * s],
            5.0,
        ),
        (2, "Heel", [g.heel_x - 0.01 * s, sole + 0.035 * s, 0.0], 5.0),
        (2, "Toe.Tip", [0.72 * g.foot, sole + 0.025 * s, 0.0], 5.0),
    ]
}

/// Adds the sternum and the two acromion markers on the torso.
fn add_torso_markers(b: &mut ModelBuilder, g: &Geometry, torso: SegmentId) {
    let s = g.scale;
    let y_supr_torso = g.middle_trunk + g.upper_trunk;
    let y_shoulder = shoulder_y(g);
    b.add_marker(
        "Sternum",
        torso,
        Vec3::new(0.09 * s, y_supr_torso - 0.05 * s, 0.0),
        1.0,
    );
    for (name, z) in [("R.Acromium", 1.0), ("L.Acromium", -1.0)] {
        b.add_marker(
            name,
            torso,
            Vec3::new(
                0.0,
                y_shoulder + 0.04 * s,
                z * (g.shoulder_half_width + 0.01 * s),
            ),
            1.0,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_fractions_sum_to_one() {
        assert!((de_leva_total_mass_fraction() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lumping_matches_parallel_axis_by_hand() {
        // Two unit masses at y = ±1 with zero own inertia: COM 0, Ixx = Izz = 2, Iyy = 0.
        let p = |y: f64| Part {
            mass: 1.0,
            com: Vec3::new(0.0, y, 0.0),
            inertia: Mat3::zeros(),
        };
        let (m, c, i) = lump(&[p(1.0), p(-1.0)]);
        assert_eq!(m, 2.0);
        assert!(c.norm() < 1e-15);
        assert!((i - Mat3::from_diagonal(&Vec3::new(2.0, 0.0, 2.0))).norm() < 1e-15);
    }

    #[test]
    fn rejects_implausible_subjects() {
        for (h, m) in [
            (0.3, 70.0),
            (f64::NAN, 70.0),
            (1.7, 5.0),
            (1.7, f64::INFINITY),
        ] {
            let e = full_body(h, m).expect_err("must fail");
            let msg = e.to_string();
            assert!(msg.contains("between"), "{msg}");
        }
    }
}
