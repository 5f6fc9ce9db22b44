//! obvhs_bvh: the obvhs baseline of bvhbench.
//!
//! Builds an obvhs `Bvh2` (PLOC, Meister & Bittner, "Parallel Locally-Ordered Clustering for
//! Bounding Volume Hierarchy Construction", IEEE TVCG 2018, followed by obvhs's parallel
//! reinsertion and leaf collapse) over axis-aligned brick boxes, times the builder alone, writes
//! the tree, and optionally times obvhs's own any-hit traversal over a set of rays.
//!
//! # Commands
//!
//! ```text
//! obvhs_bvh presets
//! obvhs_bvh build    --boxes BOXES --preset NAME [--max-prims-per-leaf N] [--repeats N] [--tree-out TREE]
//! obvhs_bvh traverse --boxes BOXES --preset NAME --rays RAYS [--max-prims-per-leaf N] [--repeats N]
//!                    [--threads N] [--hits-out HITS]
//! ```
//!
//! Presets are obvhs 0.4.0's `BvhBuildParams` constructors: `fastest` (fastest_build),
//! `very-fast`, `fast`, `medium`, `slow`, `very-slow`. `--max-prims-per-leaf` overrides the
//! preset's leaf size (1 forces one primitive per leaf; obvhs clamps it to 1..=255).
//! `--repeats N` builds (or traverses) N times and reports every run and their median.
//! Every command prints one JSON object on stdout; errors go to stderr with exit status 2.
//!
//! # File formats (all little-endian, no padding)
//!
//! Boxes (input), magic `BVHB`:
//! ```text
//! 4 bytes  magic b"BVHB"
//! u32      version = 1
//! u32      count
//! count x  { f32 lo.x, lo.y, lo.z, hi.x, hi.y, hi.z }          (24 bytes each)
//! ```
//! Primitive `i` is the `i`-th box.
//!
//! Tree (output of `build --tree-out`), magic `BVHT`:
//! ```text
//! 4 bytes  magic b"BVHT"
//! u32      version = 1
//! u32      node_count
//! u32      index_count
//! node_count x { f32 min.x, min.y, min.z, max.x, max.y, max.z, u32 prim_count, u32 first_index }
//!                                                                (32 bytes each)
//! index_count x u32 primitive index
//! ```
//! These are obvhs's `Bvh2::nodes` and `Bvh2::primitive_indices` verbatim. Node 0 is the root.
//! `prim_count == 0`: inner node whose children are nodes `first_index` and `first_index + 1`.
//! `prim_count > 0`: leaf holding primitives `indices[first_index .. first_index + prim_count]`
//! (indices into the boxes file). No boxes gives zero nodes.
//!
//! Rays (input of `traverse`), magic `BVHR`:
//! ```text
//! 4 bytes  magic b"BVHR"
//! u32      version = 1
//! u32      count
//! count x  { f32 origin.x, origin.y, origin.z, dir.x, dir.y, dir.z, tmax }   (28 bytes each)
//! ```
//! A ray covers t in [0, tmax) (obvhs compares entry distances with `< tmax`).
//!
//! Hits (output of `traverse --hits-out`), magic `BVHH`:
//! ```text
//! 4 bytes  magic b"BVHH"
//! u32      version = 1
//! u32      count
//! count x  u32 number of boxes whose entry distance along the ray is < tmax (and exit >= 0)
//! ```
//!
//! # Timing
//!
//! `build_ms` is `std::time::Instant` around the `obvhs::bvh2::builder::build_bvh2` call only
//! (PLOC + reinsertion + collapse); reading and writing files are reported as `read_ms` and
//! `write_ms`. `traverse_ms` is the wall time of all rays' any-hit traversals, split over
//! `threads` OS threads in contiguous chunks; the count of hits is accumulated per ray.

use std::collections::HashMap;
use std::fs;
use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use glam::Vec3A;
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::builder::build_bvh2;
use obvhs::ray::Ray;

const FORMAT_VERSION: u32 = 1;
const BOXES_MAGIC: &[u8; 4] = b"BVHB";
const TREE_MAGIC: &[u8; 4] = b"BVHT";
const RAYS_MAGIC: &[u8; 4] = b"BVHR";
const HITS_MAGIC: &[u8; 4] = b"BVHH";

/// Preset names accepted on the command line, with obvhs's constructor for each.
const PRESETS: [(&str, fn() -> BvhBuildParams); 6] = [
    ("fastest", BvhBuildParams::fastest_build),
    ("very-fast", BvhBuildParams::very_fast_build),
    ("fast", BvhBuildParams::fast_build),
    ("medium", BvhBuildParams::medium_build),
    ("slow", BvhBuildParams::slow_build),
    ("very-slow", BvhBuildParams::very_slow_build),
];

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(json) => {
            println!("{json}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("obvhs_bvh: {message}");
            ExitCode::from(2)
        }
    }
}

/// Dispatches the subcommand and returns the JSON line to print.
fn run(args: &[String]) -> Result<String, String> {
    let Some((command, rest)) = args.split_first() else {
        return Err("usage: obvhs_bvh presets | build ... | traverse ... (see the doc comment of main.rs)".into());
    };
    let options = parse_options(rest)?;
    match command.as_str() {
        "presets" => Ok(presets_json()),
        "build" => command_build(&options),
        "traverse" => command_traverse(&options),
        other => Err(format!("unknown command {other:?}")),
    }
}

/// Parses `--key value` pairs.
fn parse_options(args: &[String]) -> Result<HashMap<String, String>, String> {
    let mut options = HashMap::new();
    let mut it = args.iter();
    while let Some(key) = it.next() {
        let Some(name) = key.strip_prefix("--") else {
            return Err(format!("expected an option --name, got {key:?}"));
        };
        let Some(value) = it.next() else {
            return Err(format!("option {key} needs a value"));
        };
        options.insert(name.to_string(), value.clone());
    }
    Ok(options)
}

fn required<'a>(options: &'a HashMap<String, String>, name: &str) -> Result<&'a str, String> {
    options
        .get(name)
        .map(String::as_str)
        .ok_or_else(|| format!("missing option --{name}"))
}

fn parse_u32(options: &HashMap<String, String>, name: &str, default: u32) -> Result<u32, String> {
    match options.get(name) {
        None => Ok(default),
        Some(text) => text
            .parse::<u32>()
            .map_err(|_| format!("--{name} must be a non-negative integer, got {text:?}")),
    }
}

fn presets_json() -> String {
    let entries: Vec<String> = PRESETS
        .iter()
        .map(|(name, make)| format!("\"{name}\":{}", params_json(&make())))
        .collect();
    format!("{{{}}}", entries.join(","))
}

fn params_json(p: &BvhBuildParams) -> String {
    format!(
        "{{\"pre_split\":{},\"ploc_search_distance\":\"{:?}\",\"search_depth_threshold\":{},\
         \"reinsertion_batch_ratio\":{},\"post_collapse_reinsertion_batch_ratio_multiplier\":{},\
         \"sort_precision\":\"{:?}\",\"max_prims_per_leaf\":{},\"collapse_traversal_cost\":{}}}",
        p.pre_split,
        p.ploc_search_distance,
        p.search_depth_threshold,
        p.reinsertion_batch_ratio,
        p.post_collapse_reinsertion_batch_ratio_multiplier,
        p.sort_precision,
        p.max_prims_per_leaf,
        p.collapse_traversal_cost
    )
}

/// Returns the build parameters for `--preset` with `--max-prims-per-leaf` applied.
fn build_params(options: &HashMap<String, String>) -> Result<(String, BvhBuildParams), String> {
    let name = required(options, "preset")?;
    let Some((_, make)) = PRESETS.iter().find(|(n, _)| *n == name) else {
        let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
        return Err(format!("unknown preset {name:?}; one of {}", names.join(", ")));
    };
    let mut params = make();
    if options.contains_key("max-prims-per-leaf") {
        let n = parse_u32(options, "max-prims-per-leaf", 0)?;
        if n == 0 {
            return Err("--max-prims-per-leaf must be at least 1".into());
        }
        params.max_prims_per_leaf = n;
    }
    Ok((name.to_string(), params))
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

fn list_json(values: &[f64]) -> String {
    let parts: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
    format!("[{}]", parts.join(","))
}

/// Reads a file with the given magic and version; returns the record count and the payload.
fn read_framed(path: &str, magic: &[u8; 4], record_bytes: usize) -> Result<(usize, Vec<u8>), String> {
    let bytes = fs::read(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    if bytes.len() < 12 || &bytes[0..4] != magic {
        return Err(format!(
            "{path}: not a {} file (bad magic or shorter than its 12-byte header)",
            String::from_utf8_lossy(magic)
        ));
    }
    let version = u32::from_le_bytes(bytes[4..8].try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(format!("{path}: version {version}, expected {FORMAT_VERSION}"));
    }
    let count = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let expected = 12 + count * record_bytes;
    if bytes.len() != expected {
        return Err(format!(
            "{path}: {} bytes, expected {expected} for {count} records of {record_bytes} bytes",
            bytes.len()
        ));
    }
    Ok((count, bytes[12..].to_vec()))
}

fn f32_at(payload: &[u8], index: usize) -> f32 {
    f32::from_le_bytes(payload[4 * index..4 * index + 4].try_into().unwrap())
}

/// Reads brick boxes; rejects non-finite coordinates and boxes with lo > hi.
fn read_boxes(path: &str) -> Result<Vec<Aabb>, String> {
    let (count, payload) = read_framed(path, BOXES_MAGIC, 24)?;
    let mut boxes = Vec::with_capacity(count);
    for i in 0..count {
        let v: [f32; 6] = std::array::from_fn(|k| f32_at(&payload, 6 * i + k));
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("{path}: box {i} has a non-finite coordinate"));
        }
        let lo = Vec3A::new(v[0], v[1], v[2]);
        let hi = Vec3A::new(v[3], v[4], v[5]);
        if lo.cmpgt(hi).any() {
            return Err(format!("{path}: box {i} has lo > hi"));
        }
        boxes.push(Aabb::new(lo, hi));
    }
    Ok(boxes)
}

/// Reads rays; rejects non-finite values, zero directions and negative tmax.
fn read_rays(path: &str) -> Result<Vec<Ray>, String> {
    let (count, payload) = read_framed(path, RAYS_MAGIC, 28)?;
    let mut rays = Vec::with_capacity(count);
    for i in 0..count {
        let v: [f32; 7] = std::array::from_fn(|k| f32_at(&payload, 7 * i + k));
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("{path}: ray {i} has a non-finite value"));
        }
        let direction = Vec3A::new(v[3], v[4], v[5]);
        if direction == Vec3A::ZERO {
            return Err(format!("{path}: ray {i} has a zero direction"));
        }
        if v[6] < 0.0 {
            return Err(format!("{path}: ray {i} has tmax < 0"));
        }
        rays.push(Ray::new(Vec3A::new(v[0], v[1], v[2]), direction, 0.0, v[6]));
    }
    Ok(rays)
}

/// Builds `repeats` times; returns the last tree and the builder's time for each run.
fn timed_builds(boxes: &[Aabb], params: BvhBuildParams, repeats: u32) -> (Bvh2, Vec<f64>) {
    let mut times = Vec::with_capacity(repeats as usize);
    let mut bvh = Bvh2::default();
    for _ in 0..repeats {
        let mut core = Duration::default();
        let start = Instant::now();
        bvh = build_bvh2(boxes, params, &mut core);
        times.push(ms(start.elapsed()));
    }
    (bvh, times)
}

fn write_tree(path: &str, bvh: &Bvh2) -> Result<(), String> {
    let mut out = Vec::with_capacity(16 + 32 * bvh.nodes.len() + 4 * bvh.primitive_indices.len());
    out.extend_from_slice(TREE_MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(bvh.nodes.len() as u32).to_le_bytes());
    out.extend_from_slice(&(bvh.primitive_indices.len() as u32).to_le_bytes());
    for node in &bvh.nodes {
        let aabb = node.aabb();
        for v in aabb.min.to_array().into_iter().chain(aabb.max.to_array()) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&node.prim_count.to_le_bytes());
        out.extend_from_slice(&node.first_index.to_le_bytes());
    }
    for index in &bvh.primitive_indices {
        out.extend_from_slice(&index.to_le_bytes());
    }
    let mut file = fs::File::create(path).map_err(|e| format!("cannot create {path}: {e}"))?;
    file.write_all(&out).map_err(|e| format!("cannot write {path}: {e}"))
}

fn write_hits(path: &str, hits: &[u32]) -> Result<(), String> {
    let mut out = Vec::with_capacity(12 + 4 * hits.len());
    out.extend_from_slice(HITS_MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(hits.len() as u32).to_le_bytes());
    for h in hits {
        out.extend_from_slice(&h.to_le_bytes());
    }
    fs::write(path, out).map_err(|e| format!("cannot write {path}: {e}"))
}

fn build_thread_count() -> usize {
    #[cfg(feature = "parallel")]
    {
        std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|s| s.parse::<usize>().ok())
            .filter(|&n| n > 0)
            .unwrap_or_else(available_threads)
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

fn available_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn command_build(options: &HashMap<String, String>) -> Result<String, String> {
    let (preset, params) = build_params(options)?;
    let repeats = parse_u32(options, "repeats", 1)?.max(1);

    let start = Instant::now();
    let boxes = read_boxes(required(options, "boxes")?)?;
    let read_ms = ms(start.elapsed());

    let (bvh, times) = timed_builds(&boxes, params, repeats);

    let mut write_ms = 0.0;
    if let Some(path) = options.get("tree-out") {
        let start = Instant::now();
        write_tree(path, &bvh)?;
        write_ms = ms(start.elapsed());
    }
    let leaves = bvh.nodes.iter().filter(|n| n.is_leaf()).count();
    Ok(format!(
        "{{\"command\":\"build\",\"preset\":\"{preset}\",\"params\":{},\"prims\":{},\"nodes\":{},\
         \"leaves\":{leaves},\"indices\":{},\"build_ms\":{},\"build_ms_runs\":{},\"read_ms\":{read_ms},\
         \"write_ms\":{write_ms},\"build_threads\":{},\"parallel\":{}}}",
        params_json(&params),
        boxes.len(),
        bvh.nodes.len(),
        bvh.primitive_indices.len(),
        median(&times),
        list_json(&times),
        build_thread_count(),
        cfg!(feature = "parallel"),
    ))
}

/// Counts, for each ray, the boxes it enters before tmax, with obvhs's any-hit traversal.
fn any_hit_counts(bvh: &Bvh2, boxes: &[Aabb], rays: &[Ray], threads: usize) -> Vec<u32> {
    let mut hits = vec![0u32; rays.len()];
    if rays.is_empty() {
        return hits;
    }
    let chunk = rays.len().div_ceil(threads.max(1));
    std::thread::scope(|scope| {
        for (ray_chunk, hit_chunk) in rays.chunks(chunk).zip(hits.chunks_mut(chunk)) {
            scope.spawn(move || {
                for (ray, count) in ray_chunk.iter().zip(hit_chunk.iter_mut()) {
                    let mut n = 0u32;
                    bvh.ray_traverse_anyhit(*ray, |r, id| {
                        let prim = bvh.primitive_indices[id] as usize;
                        if boxes[prim].intersect_ray(r) < r.tmax {
                            n += 1;
                        }
                    });
                    *count = n;
                }
            });
        }
    });
    hits
}

fn command_traverse(options: &HashMap<String, String>) -> Result<String, String> {
    let (preset, params) = build_params(options)?;
    let repeats = parse_u32(options, "repeats", 1)?.max(1);
    let threads = parse_u32(options, "threads", available_threads() as u32)?.max(1) as usize;

    let start = Instant::now();
    let boxes = read_boxes(required(options, "boxes")?)?;
    let rays = read_rays(required(options, "rays")?)?;
    let read_ms = ms(start.elapsed());

    let (bvh, build_times) = timed_builds(&boxes, params, 1);

    let mut times = Vec::with_capacity(repeats as usize);
    let mut hits = Vec::new();
    for _ in 0..repeats {
        let start = Instant::now();
        hits = any_hit_counts(&bvh, &boxes, &rays, threads);
        times.push(ms(start.elapsed()));
    }
    if let Some(path) = options.get("hits-out") {
        write_hits(path, &hits)?;
    }
    let total: u64 = hits.iter().map(|&h| h as u64).sum();
    let rays_hit = hits.iter().filter(|&&h| h > 0).count();
    Ok(format!(
        "{{\"command\":\"traverse\",\"preset\":\"{preset}\",\"prims\":{},\"nodes\":{},\"rays\":{},\
         \"hits\":{total},\"rays_hit\":{rays_hit},\"traverse_ms\":{},\"traverse_ms_runs\":{},\
         \"threads\":{threads},\"build_ms\":{},\"read_ms\":{read_ms}}}",
        boxes.len(),
        bvh.nodes.len(),
        rays.len(),
        median(&times),
        list_json(&times),
        build_times[0],
    ))
}
