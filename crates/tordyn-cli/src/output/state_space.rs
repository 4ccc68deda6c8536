//! The exported state space as bytes: numpy's `.npz`, MATLAB's `.mat` (level 5) and JSON.
//!
//! Every file carries the mark of its writer ([`MARK`]) so that a later export replaces only
//! files tordyn wrote ([`written_by_tordyn`]).
//!
//! `.npy` and MAT v5 are written by hand: both are short fixed layouts (a header and the
//! raw little-endian values), and the crates that write them either pull in a Python-literal
//! parser (npyz) and an old zip, or need a newer compiler than the workspace's 1.85
//! (ndarray-npy); no maintained crate writes MAT v5 (matfile only reads it).

use std::io::{Cursor, Write};

use faer::Mat;
use tordyn_core::control::state_space::StateSpace;

/// Who wrote the file.
pub const MARK: &str = "tordyn export";

/// What the files say about the system besides its matrices.
pub struct Description<'a> {
    pub model: &'a str,
    pub structural_model: &'a str,
    pub rings: &'a str,
    pub damper_d_nms_per_rad: &'a [f64],
}

fn names(ss: &StateSpace) -> [(&'static str, Vec<String>); 4] {
    [
        ("states", ss.states.clone()),
        ("inputs", ss.inputs.iter().map(|i| i.name.clone()).collect()),
        (
            "outputs",
            ss.outputs.iter().map(|o| o.name.clone()).collect(),
        ),
        (
            "output_units",
            ss.outputs.iter().map(|o| o.unit.to_string()).collect(),
        ),
    ]
}

fn matrices(ss: &StateSpace) -> [(&'static str, &Mat<f64>); 4] {
    [("A", &ss.a), ("B", &ss.b), ("C", &ss.c), ("D", &ss.d)]
}

/// JSON: the matrices as arrays of rows (shortest round-trip decimals).
pub fn json(ss: &StateSpace, about: &Description) -> anyhow::Result<Vec<u8>> {
    let rows = |m: &Mat<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect()
    };
    let mut v = serde_json::json!({
        "written_by": MARK,
        "model": about.model,
        "structural_model": about.structural_model,
        "rings": about.rings,
        "damper_d_nms_per_rad": about.damper_d_nms_per_rad,
    });
    for (name, list) in names(ss) {
        v[name] = serde_json::json!(list);
    }
    for (name, m) in matrices(ss) {
        v[name] = serde_json::json!(rows(m));
    }
    Ok(serde_json::to_vec_pretty(&v)?)
}

/// One `.npy` (format 1.0): the header dict padded to a multiple of 64 bytes, then the data.
fn npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims = match shape {
        [n] => format!("({n},)"),
        s => format!(
            "({})",
            s.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    out.extend(data);
    out
}

/// A float64 matrix as `.npy` (row-major).
fn npy_matrix(m: &Mat<f64>) -> Vec<u8> {
    let data: Vec<u8> = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .flat_map(f64::to_le_bytes)
        .collect();
    npy("<f8", &[m.nrows(), m.ncols()], &data)
}

/// Strings as a numpy unicode array (`<U<width>`, UCS-4, zero-padded).
fn npy_strings(list: &[String]) -> Vec<u8> {
    let width = list
        .iter()
        .map(|s| s.chars().count())
        .max()
        .unwrap_or(0)
        .max(1);
    let mut data = Vec::with_capacity(4 * width * list.len());
    for s in list {
        let n = s.chars().count();
        data.extend(s.chars().flat_map(|c| (c as u32).to_le_bytes()));
        data.extend(std::iter::repeat_n(0u8, 4 * (width - n)));
    }
    npy(&format!("<U{width}"), &[list.len()], &data)
}

/// `.npz`: `numpy.load(path)` gives `A`, `B`, `C`, `D`, the name arrays and `written_by`.
pub fn npz(ss: &StateSpace, about: &Description) -> anyhow::Result<Vec<u8>> {
    use zip::write::SimpleFileOptions;
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let mut member = |name: &str, bytes: Vec<u8>| -> anyhow::Result<()> {
        zip.start_file(format!("{name}.npy"), options)?;
        zip.write_all(&bytes)?;
        Ok(())
    };
    member("written_by", npy_strings(&[MARK.to_string()]))?;
    for (name, m) in matrices(ss) {
        member(name, npy_matrix(m))?;
    }
    for (name, list) in names(ss) {
        member(name, npy_strings(&list))?;
    }
    member(
        "damper_d_nms_per_rad",
        npy(
            "<f8",
            &[about.damper_d_nms_per_rad.len()],
            &about
                .damper_d_nms_per_rad
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<_>>(),
        ),
    )?;
    member(
        "structural_model",
        npy_strings(&[about.structural_model.into()]),
    )?;
    member("rings", npy_strings(&[about.rings.into()]))?;
    member("model", npy_strings(&[about.model.into()]))?;
    Ok(zip.finish()?.into_inner())
}

/// MAT v5 data element: type, byte count, data padded to 8 bytes.
fn mat_element(out: &mut Vec<u8>, kind: u32, data: &[u8]) {
    out.extend(kind.to_le_bytes());
    out.extend((data.len() as u32).to_le_bytes());
    out.extend(data);
    out.extend(std::iter::repeat_n(0u8, (8 - data.len() % 8) % 8));
}

const MI_INT8: u32 = 1;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_DOUBLE: u32 = 9;
const MI_MATRIX: u32 = 14;
const MX_CHAR_CLASS: u32 = 4;
const MX_DOUBLE_CLASS: u32 = 6;

/// One MAT v5 variable: `class` with `rows x cols` values of `kind` in column-major `data`.
fn mat_variable(
    out: &mut Vec<u8>,
    name: &str,
    class: u32,
    dims: (usize, usize),
    kind: u32,
    data: &[u8],
) {
    let mut body = Vec::new();
    let flags: Vec<u8> = [class, 0].iter().flat_map(|v| v.to_le_bytes()).collect();
    mat_element(&mut body, MI_UINT32, &flags);
    let d: Vec<u8> = [dims.0 as i32, dims.1 as i32]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    mat_element(&mut body, MI_INT32, &d);
    mat_element(&mut body, MI_INT8, name.as_bytes());
    mat_element(&mut body, kind, data);
    mat_element(out, MI_MATRIX, &body);
}

fn mat_matrix(out: &mut Vec<u8>, name: &str, m: &Mat<f64>) {
    let data: Vec<u8> = (0..m.ncols())
        .flat_map(|j| (0..m.nrows()).map(move |i| m[(i, j)]))
        .flat_map(f64::to_le_bytes)
        .collect();
    mat_variable(
        out,
        name,
        MX_DOUBLE_CLASS,
        (m.nrows(), m.ncols()),
        MI_DOUBLE,
        &data,
    );
}

/// Strings as a char matrix, one per row, padded with spaces (MATLAB's `char(...)`).
fn mat_strings(out: &mut Vec<u8>, name: &str, list: &[String]) {
    let rows: Vec<Vec<u16>> = list.iter().map(|s| s.encode_utf16().collect()).collect();
    let width = rows.iter().map(Vec::len).max().unwrap_or(0);
    let data: Vec<u8> = (0..width)
        .flat_map(|j| {
            rows.iter()
                .map(move |r| r.get(j).copied().unwrap_or(b' ' as u16))
        })
        .flat_map(u16::to_le_bytes)
        .collect();
    mat_variable(
        out,
        name,
        MX_CHAR_CLASS,
        (rows.len(), width),
        MI_UINT16,
        &data,
    );
}

/// `.mat` (level 5): `scipy.io.loadmat(path)` or Octave's `load` give the same variables as
/// the `.npz`.
pub fn mat(ss: &StateSpace, about: &Description) -> anyhow::Result<Vec<u8>> {
    let text = format!(
        "MATLAB 5.0 MAT-file, written by {MARK}: state space of {}",
        about.model
    );
    let mut header: Vec<u8> = text.bytes().take(116).collect();
    header.resize(116, b' ');
    header.extend([0u8; 8]);
    header.extend(0x0100u16.to_le_bytes());
    header.extend(b"IM");
    let mut out = header;
    for (name, m) in matrices(ss) {
        mat_matrix(&mut out, name, m);
    }
    for (name, list) in names(ss) {
        mat_strings(&mut out, name, &list);
    }
    let d = Mat::<f64>::from_fn(1, about.damper_d_nms_per_rad.len(), |_, j| {
        about.damper_d_nms_per_rad[j]
    });
    mat_matrix(&mut out, "damper_d_nms_per_rad", &d);
    mat_strings(
        &mut out,
        "structural_model",
        &[about.structural_model.into()],
    );
    mat_strings(&mut out, "rings", &[about.rings.into()]);
    mat_strings(&mut out, "written_by", &[MARK.into()]);
    Ok(out)
}

/// Whether the file's bytes are one of tordyn's exports (any of the three formats).
pub fn written_by_tordyn(bytes: &[u8]) -> bool {
    let mat = format!("MATLAB 5.0 MAT-file, written by {MARK}");
    if bytes.starts_with(mat.as_bytes()) {
        return true;
    }
    // The first member of our zip is `written_by.npy` (local header: name at byte 30).
    let name = b"written_by.npy";
    if bytes.starts_with(b"PK\x03\x04") && bytes.get(30..30 + name.len()) == Some(name) {
        return true;
    }
    serde_json::from_slice::<serde_json::Value>(bytes)
        .is_ok_and(|v| v.get("written_by").and_then(|w| w.as_str()) == Some(MARK))
}
