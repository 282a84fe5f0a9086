//! The C3D writer: what [`read_c3d`](super::read_c3d) reads, ezc3d reads too.

use std::path::Path;

use super::bytes::{BLOCK, Processor};
use super::groups::{COP_POLY_UNIT_POWER, channels_needed};
use super::{C3dData, per_metre, unit_symbol};
use crate::error::{Error, Result};

/// How point (and analog) values are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PointStorage {
    /// 4-byte floats (`POINT:SCALE < 0`): values as they are, rounded to `f32`.
    #[default]
    Float,
    /// 16-bit integers (`POINT:SCALE > 0`): points on a power-of-two grid fitting the
    /// largest coordinate in 32000 steps, analogs likewise per channel (`ANALOG:SCALE`).
    Integer,
}

/// Options of [`write_c3d_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WriteOptions {
    /// Number encoding (default Intel).
    pub processor: Processor,
    /// Float (default) or integer storage.
    pub storage: PointStorage,
}

/// Writes `data` as an Intel-float C3D file, atomically (see [`c3d_bytes`]).
pub fn write_c3d(path: &Path, data: &C3dData) -> Result<()> {
    write_c3d_with(path, data, &WriteOptions::default())
}

/// Writes `data` as a C3D file with `options`, atomically (see [`c3d_bytes`]).
pub fn write_c3d_with(path: &Path, data: &C3dData, options: &WriteOptions) -> Result<()> {
    crate::io::write_atomic(path, &c3d_bytes(data, options)?)
}

/// A power of two `s` with `max_abs / s <= 32000` (1 for 0): a stable grid for the integer
/// form and for residual words, unchanged by a last-digit change in the data.
fn grid_scale(max_abs: f64) -> f64 {
    if !(max_abs.is_finite() && max_abs > 0.0) {
        return 1.0;
    }
    let e = (max_abs / 32000.0).log2().ceil().clamp(-100.0, 100.0) as i32;
    2f64.powi(e)
}

/// A parameter under construction.
struct Rec {
    group: i8,
    name: String,
    body: Vec<u8>, // type, dims, data (after the next-record offset), without description
}

struct ParamWriter {
    processor: Processor,
    groups: Vec<(i8, String, String)>,
    recs: Vec<Rec>,
}

impl ParamWriter {
    fn group(&mut self, id: i8, name: &str, desc: &str) {
        self.groups.push((id, name.into(), desc.into()));
    }

    fn raw(&mut self, group: i8, name: &str, ty: i8, dims: &[usize], data: Vec<u8>) -> Result<()> {
        let mut body = vec![ty as u8, dims.len() as u8];
        for &d in dims {
            let d = u8::try_from(d).map_err(|_| {
                Error::invalid(
                    format!("C3D parameter {name}"),
                    "dimensions of at most 255",
                    format!("{dims:?}"),
                )
            })?;
            body.push(d);
        }
        body.extend(data);
        self.recs.push(Rec {
            group,
            name: name.into(),
            body,
        });
        Ok(())
    }

    fn ints(&mut self, group: i8, name: &str, v: &[i16], dims: &[usize]) -> Result<()> {
        let mut data = Vec::with_capacity(2 * v.len());
        for &x in v {
            self.processor.put_i16(&mut data, x);
        }
        self.raw(group, name, 2, dims, data)
    }

    fn int(&mut self, group: i8, name: &str, v: i16) -> Result<()> {
        self.ints(group, name, &[v], &[])
    }

    fn floats(&mut self, group: i8, name: &str, v: &[f64], dims: &[usize]) -> Result<()> {
        let mut data = Vec::with_capacity(4 * v.len());
        for &x in v {
            self.processor.put_f32(&mut data, x);
        }
        self.raw(group, name, 4, dims, data)
    }

    fn float(&mut self, group: i8, name: &str, v: f64) -> Result<()> {
        self.floats(group, name, &[v], &[])
    }

    fn string(&mut self, group: i8, name: &str, s: &str) -> Result<()> {
        self.raw(group, name, -1, &[s.len()], s.as_bytes().to_vec())
    }

    /// A list of strings padded to the longest, split into `name`, `name2`, ... by 255.
    fn strings(&mut self, group: i8, name: &str, v: &[String]) -> Result<()> {
        let chunks: Vec<&[String]> = if v.is_empty() {
            vec![&[]]
        } else {
            v.chunks(255).collect()
        };
        for (i, chunk) in chunks.into_iter().enumerate() {
            let len = chunk.iter().map(String::len).max().unwrap_or(0).max(1);
            let mut data = Vec::with_capacity(len * chunk.len());
            for s in chunk {
                data.extend_from_slice(s.as_bytes());
                data.extend(std::iter::repeat_n(b' ', len - s.len()));
            }
            let pname = if i == 0 {
                name.to_string()
            } else {
                format!("{name}{}", i + 1)
            };
            self.raw(group, &pname, -1, &[len, chunk.len()], data)?;
        }
        Ok(())
    }

    /// The parameter section (whole blocks), header bytes included.
    fn finish(&self) -> Result<Vec<u8>> {
        let mut out = vec![1u8, 0x50, 0, self.processor.code()];
        let mut records: Vec<(i8, String, Vec<u8>)> = Vec::new(); // group id, name, rest
        for (id, name, desc) in &self.groups {
            let mut rest = vec![desc.len() as u8];
            rest.extend_from_slice(desc.as_bytes());
            records.push((-id, name.clone(), rest));
        }
        for r in &self.recs {
            let mut rest = r.body.clone();
            rest.push(0); // empty description
            records.push((r.group, r.name.clone(), rest));
        }
        let n = records.len();
        for (i, (id, name, rest)) in records.into_iter().enumerate() {
            let name_len = i8::try_from(name.len())
                .map_err(|_| Error::invalid("C3D parameter name", "at most 127 bytes", &name))?;
            out.push(name_len as u8);
            out.push(id as u8);
            out.extend_from_slice(name.as_bytes());
            let next = if i + 1 == n {
                0
            } else {
                i16::try_from(rest.len() + 2).map_err(|_| {
                    Error::invalid(
                        format!("C3D parameter {name}"),
                        "a record of at most 32765 bytes",
                        rest.len(),
                    )
                })?
            };
            self.processor.put_i16(&mut out, next);
            out.extend(rest);
        }
        let blocks = out.len().div_ceil(BLOCK);
        let blocks_u8 = u8::try_from(blocks)
            .map_err(|_| Error::invalid("C3D parameter section", "at most 255 blocks", blocks))?;
        out[2] = blocks_u8;
        out.resize(blocks * BLOCK, 0);
        Ok(out)
    }
}

const POINT: i8 = 1;
const ANALOG: i8 = 2;
const FORCE_PLATFORM: i8 = 3;
const EVENT: i8 = 4;

/// The bytes of a C3D file holding `data`.
///
/// Written: header (with the first 18 events), groups `POINT` (`USED SCALE RATE DATA_START
/// FRAMES LABELS DESCRIPTIONS UNITS`), `ANALOG` (`USED LABELS DESCRIPTIONS GEN_SCALE SCALE
/// OFFSET UNITS RATE FORMAT BITS`), `FORCE_PLATFORM` (`USED TYPE ZERO CORNERS ORIGIN CHANNEL`
/// and `CAL_MATRIX` when a plate has one), `EVENT` (`USED CONTEXTS LABELS DESCRIPTIONS
/// TIMES`); then the frames. Points are written in `markers.original_units`; missing points
/// (NaN) as zeros with residual -1; residuals as given (missing ones -1; all 0 when
/// `residuals` is empty). Float analogs are written with scale 1 and offset 0. The first
/// frame number is `markers.frame_numbers[0]`; C3D stores no time, so a reader puts frame
/// `f` at `(f - 1) / rate`.
///
/// Errors: markers that do not validate; residuals, analog or force-plate data of the wrong
/// size; an analog rate that is not a whole multiple of the point rate; more than 65535
/// frames, points or analog values per frame, or 255 analog channels; force-plate channels
/// outside the analog channels; names longer than 127 or strings longer than 255 bytes.
pub fn c3d_bytes(data: &C3dData, options: &WriteOptions) -> Result<Vec<u8>> {
    let m = &data.markers;
    m.validate()?;
    let is_float = options.storage == PointStorage::Float;
    let spf = check_sizes(data)?;
    let unit_per_metre = per_metre(&m.original_units).unwrap_or(1000.0);
    // Points in file units, and their grid.
    let file_xyz: Vec<f64> = m.positions.iter().map(|v| v * unit_per_metre).collect();
    let max_abs = file_xyz
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |acc, v| acc.max(v.abs()));
    let scale = grid_scale(max_abs);
    let point_scale = if is_float { -scale } else { scale };
    let analog_scales = analog_scales(data, is_float);
    let (params, data_start) = parameter_section(
        data,
        options.processor,
        point_scale,
        &analog_scales,
        unit_per_metre,
    )?;
    let (nf, np, nc) = (m.n_frames(), m.n_markers(), data.analog.n_channels());
    let mut out = Vec::with_capacity(BLOCK + params.len() + nf * (np * 16 + nc * spf * 4));
    header_block(
        &mut out,
        data,
        options.processor,
        point_scale,
        data_start,
        spf,
    );
    out.extend(params);
    let grid = FrameGrid {
        processor: options.processor,
        is_float,
        scale,
        analog_scales: &analog_scales,
        spf,
    };
    write_frames(&mut out, data, &file_xyz, &grid);
    let len = out.len().div_ceil(BLOCK) * BLOCK;
    out.resize(len, 0);
    Ok(out)
}

/// Checks the sizes a C3D can hold against the markers: residuals per point and frame,
/// analog samples per frame (returned: the analog rate over the point rate), units and
/// descriptions per channel, at most 255 channels, 65535 points, analog values per frame
/// and last frame number.
fn check_sizes(data: &C3dData) -> Result<usize> {
    let m = &data.markers;
    let nf = m.n_frames();
    let np = m.n_markers();
    if !data.residuals.is_empty() && data.residuals.len() != nf * np {
        return Err(Error::shape(
            "residuals",
            format!("{nf} frames x {np} points"),
            data.residuals.len(),
        ));
    }
    let a = &data.analog;
    let nc = a.n_channels();
    let spf = data.samples_per_frame().ok_or_else(|| {
        Error::invalid(
            "analog rate",
            format!("a whole multiple of the point rate {} Hz", m.rate),
            a.rate,
        )
    })?;
    let ns = nf * spf;
    if nc > 0 && (a.n_samples() != ns || a.data.len() != ns * nc) {
        return Err(Error::shape(
            "analog data",
            format!("{ns} samples ({nf} frames x {spf}) x {nc} channels"),
            format!("{} samples, {} values", a.n_samples(), a.data.len()),
        ));
    }
    for (what, v) in [
        ("analog units", &a.units),
        ("analog descriptions", &a.descriptions),
    ] {
        if !v.is_empty() && v.len() != nc {
            return Err(Error::shape(what, nc, v.len()));
        }
    }
    if nc > 255 {
        return Err(Error::invalid(
            "analog channels",
            "at most 255 (ANALOG:SCALE and OFFSET are one parameter each)",
            nc,
        ));
    }
    let (_, last) = frame_range(data);
    if np > 65535 {
        return Err(too_big("points", np));
    }
    if nc * spf > 65535 {
        return Err(too_big("analog values per frame", nc * spf));
    }
    if last > 65535 {
        return Err(too_big("last frame number", last as usize));
    }
    Ok(spf)
}

/// The error for a count above what a 16-bit C3D word holds.
fn too_big(what: &str, v: usize) -> Error {
    Error::invalid(what, "at most 65535", v)
}

/// The first (at least 1) and last frame numbers of the markers.
fn frame_range(data: &C3dData) -> (i64, i64) {
    let m = &data.markers;
    let first = m.frame_numbers.first().copied().unwrap_or(1).max(1);
    (first, first + m.n_frames() as i64 - 1)
}

/// Analog scales: 1 for float storage; a per-channel grid for integers.
fn analog_scales(data: &C3dData, is_float: bool) -> Vec<f64> {
    let a = &data.analog;
    (0..a.n_channels())
        .map(|j| {
            if is_float {
                1.0
            } else {
                grid_scale(
                    a.channel(j)
                        .iter()
                        .filter(|v| v.is_finite())
                        .fold(0.0f64, |acc, v| acc.max(v.abs())),
                )
            }
        })
        .collect()
}

/// The parameter section (POINT, ANALOG, FORCE_PLATFORM, EVENT) and the block the data
/// section starts at (POINT:DATA_START, patched in once the section's size is known).
fn parameter_section(
    data: &C3dData,
    proc: Processor,
    point_scale: f64,
    analog_scales: &[f64],
    unit_per_metre: f64,
) -> Result<(Vec<u8>, usize)> {
    let m = &data.markers;
    let a = &data.analog;
    let (nf, np, nc) = (m.n_frames(), m.n_markers(), a.n_channels());
    let mut pw = ParamWriter {
        processor: proc,
        groups: Vec::new(),
        recs: Vec::new(),
    };
    pw.group(POINT, "POINT", "3-D point parameters");
    pw.group(ANALOG, "ANALOG", "Analog data parameters");
    pw.group(
        FORCE_PLATFORM,
        "FORCE_PLATFORM",
        "Force platform parameters",
    );
    pw.group(EVENT, "EVENT", "Events");
    pw.int(POINT, "USED", np as u16 as i16)?;
    pw.float(POINT, "SCALE", point_scale)?;
    pw.float(POINT, "RATE", m.rate)?;
    let data_start_index = pw.recs.len();
    pw.int(POINT, "DATA_START", 0)?; // patched below
    pw.int(POINT, "FRAMES", nf as u16 as i16)?;
    pw.strings(POINT, "LABELS", &m.names)?;
    pw.strings(POINT, "DESCRIPTIONS", &vec![String::new(); np])?;
    pw.string(POINT, "UNITS", unit_symbol(unit_per_metre))?;

    pw.int(ANALOG, "USED", nc as i16)?;
    pw.strings(ANALOG, "LABELS", &a.labels)?;
    let pad = |v: &Vec<String>| {
        if v.is_empty() {
            vec![String::new(); nc]
        } else {
            v.clone()
        }
    };
    pw.strings(ANALOG, "DESCRIPTIONS", &pad(&a.descriptions))?;
    pw.float(ANALOG, "GEN_SCALE", 1.0)?;
    pw.floats(ANALOG, "SCALE", analog_scales, &[nc])?;
    pw.ints(ANALOG, "OFFSET", &vec![0; nc], &[nc])?;
    pw.strings(ANALOG, "UNITS", &pad(&a.units))?;
    pw.float(ANALOG, "RATE", if nc > 0 { a.rate } else { m.rate })?;
    pw.string(ANALOG, "FORMAT", "SIGNED")?;
    pw.ints(ANALOG, "BITS", &[16], &[1])?;

    write_force_plates(&mut pw, data, nc, unit_per_metre)?;
    write_events(&mut pw, data)?;

    // Patch DATA_START once the section size is known (the value does not change the size).
    let n_param_blocks = pw.finish()?.len() / BLOCK;
    let data_start = 2 + n_param_blocks;
    let data_start_u16 =
        u16::try_from(data_start).map_err(|_| too_big("data start block", data_start))?;
    if let Some(r) = pw.recs.get_mut(data_start_index) {
        r.body = vec![2, 0];
        proc.put_i16(&mut r.body, data_start_u16 as i16);
    }
    Ok((pw.finish()?, data_start))
}

/// The EVENT group: contexts, labels, descriptions and times (finite) of the events.
fn write_events(pw: &mut ParamWriter, data: &C3dData) -> Result<()> {
    let ev = &data.events;
    if ev.iter().any(|e| !e.time.is_finite()) {
        return Err(Error::invalid(
            "event times",
            "finite numbers",
            "NaN or infinity",
        ));
    }
    pw.int(
        EVENT,
        "USED",
        i16::try_from(ev.len()).map_err(|_| too_big("events", ev.len()))?,
    )?;
    let contexts: Vec<String> = ev.iter().map(|e| e.context.clone()).collect();
    let labels: Vec<String> = ev.iter().map(|e| e.label.clone()).collect();
    pw.strings(EVENT, "CONTEXTS", &contexts)?;
    pw.strings(EVENT, "LABELS", &labels)?;
    pw.strings(EVENT, "DESCRIPTIONS", &vec![String::new(); ev.len()])?;
    let times: Vec<f64> = ev.iter().flat_map(|e| [0.0, e.time]).collect();
    pw.floats(EVENT, "TIMES", &times, &[2, ev.len()])?;
    Ok(())
}

/// The 512-byte header block: counts, frame range, scale, data start, rates and the
/// first 18 events (times, display flags, 4-character labels).
fn header_block(
    out: &mut Vec<u8>,
    data: &C3dData,
    proc: Processor,
    point_scale: f64,
    data_start: usize,
    spf: usize,
) {
    let m = &data.markers;
    let (np, nc) = (m.n_markers(), data.analog.n_channels());
    let (first, last) = frame_range(data);
    let ev = &data.events;
    out.push(2);
    out.push(0x50);
    let u16w = |out: &mut Vec<u8>, v: usize| proc.put_u16(out, v as u16);
    u16w(out, np); // word 2
    u16w(out, nc * spf); // 3
    u16w(out, first as usize); // 4
    u16w(out, last as usize); // 5
    u16w(out, 10); // 6: max interpolation gap
    proc.put_f32(out, point_scale); // 7-8
    u16w(out, data_start); // 9
    u16w(out, spf); // 10
    proc.put_f32(out, m.rate); // 11-12
    out.resize(294, 0); // words 13-147
    u16w(out, 0); // 148: no label/range section
    u16w(out, 0); // 149
    u16w(out, 12345); // 150: 4-character event labels
    let nh = ev.len().min(18);
    u16w(out, nh); // 151
    u16w(out, 0); // 152
    for i in 0..18 {
        proc.put_f32(out, ev.get(i).map_or(0.0, |e| e.time)); // 153-188
    }
    for i in 0..18 {
        out.push(u8::from(i < nh)); // 189-197: display flags
    }
    u16w(out, 0); // 198
    for i in 0..18 {
        let mut label = [b' '; 4];
        if let Some(e) = ev.get(i) {
            for (slot, c) in label.iter_mut().zip(e.label.bytes()) {
                *slot = c;
            }
        }
        out.extend_from_slice(&label); // 199-234
    }
    out.resize(BLOCK, 0);
}

/// How frames are stored: byte order, float or integer, the point grid, the per-channel
/// analog grids and analog samples per frame.
struct FrameGrid<'a> {
    processor: Processor,
    is_float: bool,
    scale: f64,
    analog_scales: &'a [f64],
    spf: usize,
}

/// The data section: per frame, every point (`file_xyz` in file units; missing where
/// not finite or its residual is negative) and the frame's analog samples.
fn write_frames(out: &mut Vec<u8>, data: &C3dData, file_xyz: &[f64], g: &FrameGrid) {
    let m = &data.markers;
    let a = &data.analog;
    let (nf, np, nc) = (m.n_frames(), m.n_markers(), a.n_channels());
    let proc = g.processor;
    let residual_of = |f: usize, p: usize| -> f64 {
        if data.residuals.is_empty() {
            0.0
        } else {
            data.residuals.get(f * np + p).copied().unwrap_or(0.0)
        }
    };
    for f in 0..nf {
        for p in 0..np {
            let i = 3 * (f * np + p);
            let xyz = match file_xyz.get(i..i + 3) {
                Some([x, y, z]) => [*x, *y, *z],
                _ => [f64::NAN; 3],
            };
            let r = residual_of(f, p);
            let present = xyz.iter().all(|v| v.is_finite()) && r >= 0.0;
            write_point(out, proc, g.is_float, g.scale, present.then_some((xyz, r)));
        }
        for s in 0..g.spf {
            let row = (f * g.spf + s) * nc;
            for (j, sc) in g.analog_scales.iter().enumerate() {
                let v = a.data.get(row + j).copied().unwrap_or(0.0);
                if g.is_float {
                    proc.put_f32(out, v);
                } else {
                    proc.put_i16(out, to_i16(v / sc));
                }
            }
        }
    }
}

fn to_i16(v: f64) -> i16 {
    if v.is_finite() {
        v.round().clamp(-32768.0, 32767.0) as i16
    } else {
        0
    }
}

/// One point record (`None`: missing).
fn write_point(
    out: &mut Vec<u8>,
    proc: Processor,
    is_float: bool,
    scale: f64,
    point: Option<([f64; 3], f64)>,
) {
    match (is_float, point) {
        (true, None) => {
            for _ in 0..3 {
                proc.put_f32(out, 0.0);
            }
            proc.put_f32(out, -1.0); // high half negative: missing, for every processor
        }
        (true, Some((xyz, r))) => {
            for v in xyz {
                proc.put_f32(out, v);
            }
            // Camera mask (high byte) 0, residual (low byte) in units of the scale.
            proc.put_f32(out, residual_byte(r, scale));
        }
        (false, None) => {
            for _ in 0..3 {
                proc.put_i16(out, 0);
            }
            proc.put_i16(out, -1);
        }
        (false, Some((xyz, r))) => {
            for v in xyz {
                proc.put_i16(out, to_i16(v / scale));
            }
            proc.put_i16(out, residual_byte(r, scale) as i16);
        }
    }
}

/// The residual byte of the fourth point word (`r / scale` rounded, 0..=255).
fn residual_byte(r: f64, scale: f64) -> f64 {
    (r / scale).round().clamp(0.0, 255.0)
}

fn write_force_plates(
    pw: &mut ParamWriter,
    data: &C3dData,
    nc: usize,
    unit_per_metre: f64,
) -> Result<()> {
    let plates = &data.force_plates;
    let n = plates.len();
    pw.int(FORCE_PLATFORM, "USED", i16::try_from(n).unwrap_or(i16::MAX))?;
    if n > 255 {
        return Err(Error::invalid("force plates", "at most 255", n));
    }
    let mut types = Vec::with_capacity(n);
    let mut corners = Vec::with_capacity(12 * n);
    let mut origins = Vec::with_capacity(3 * n);
    let rows = plates
        .iter()
        .map(|p| p.channels.len())
        .max()
        .unwrap_or(6)
        .max(6);
    let mut channels = Vec::with_capacity(rows * n);
    for (k, p) in plates.iter().enumerate() {
        types.push(i16::try_from(p.plate_type).map_err(|_| {
            Error::invalid(
                format!("force plate {} type", k + 1),
                "a 16-bit integer",
                p.plate_type,
            )
        })?);
        for c in &p.corners {
            corners.extend(c.iter().map(|v| v * unit_per_metre));
        }
        origins.extend(p.origin.iter().map(|v| v * unit_per_metre));
        if let Some(need) = channels_needed(p.plate_type)
            && p.channels.len() < need
        {
            return Err(Error::shape(
                format!("force plate {} channels (type {})", k + 1, p.plate_type),
                need,
                p.channels.len(),
            ));
        }
        for r in 0..rows {
            match p.channels.get(r) {
                Some(&c) if c < nc => channels.push(c as i16 + 1),
                Some(&c) => {
                    return Err(Error::invalid(
                        format!("force plate {} channel {}", k + 1, r + 1),
                        format!("a 0-based index below the {nc} analog channels"),
                        c,
                    ));
                }
                None => channels.push(0),
            }
        }
    }
    pw.ints(FORCE_PLATFORM, "TYPE", &types, &[n])?;
    pw.ints(FORCE_PLATFORM, "ZERO", &[1, 0], &[2])?;
    pw.floats(FORCE_PLATFORM, "CORNERS", &corners, &[3, 4, n])?;
    pw.floats(FORCE_PLATFORM, "ORIGIN", &origins, &[3, n])?;
    pw.ints(FORCE_PLATFORM, "CHANNEL", &channels, &[rows, n])?;
    if plates.iter().any(|p| p.cal_matrix.is_some()) {
        let mut cal = Vec::with_capacity(36 * n);
        for p in plates {
            let c = p.cal_matrix.unwrap_or([[0.0; 6]; 6]);
            for j in 0..6 {
                for row in &c {
                    cal.push(row[j]); // first dimension (row) fastest
                }
            }
        }
        pw.floats(FORCE_PLATFORM, "CAL_MATRIX", &cal, &[6, 6, n])?;
    }
    if plates.iter().any(|p| p.cop_poly.is_some()) {
        // 6 x 2 x plates as Qualisys writes it, back in the file's length unit; zeros
        // (no correction) for the plates without one.
        let mut poly = Vec::with_capacity(12 * n);
        for (k, p) in plates.iter().enumerate() {
            let c = p.cop_poly.unwrap_or([0.0; 12]);
            if let Some(v) = c.iter().find(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    format!("force plate {} cop_poly", k + 1),
                    "finite coefficients",
                    v,
                ));
            }
            poly.extend(
                c.iter()
                    .zip(COP_POLY_UNIT_POWER)
                    .map(|(v, e)| v / unit_per_metre.powi(e)),
            );
        }
        pw.floats(FORCE_PLATFORM, "FPCOPPOLY", &poly, &[6, 2, n])?;
    }
    Ok(())
}
