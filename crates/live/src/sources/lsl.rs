//! The Lab Streaming Layer source: an inlet on a string stream (one channel, each sample one
//! CSV row or header, as on the other sources), through liblsl loaded at run time, so building
//! meshgaze needs no C++ toolchain. liblsl is found at `MESHGAZE_LSL_LIB`, on the loader's
//! path, or inside an installed `pylsl` (whose wheels ship it: `pip install pylsl`).

use std::ffi::{c_char, c_double, c_int, c_void, CStr, CString};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use libloading::{Library, Symbol};

use crate::protocol::Peer;
use crate::sources::{Event, Events};

/// liblsl's channel format code of string streams (`cft_string`).
const CFT_STRING: c_int = 3;
/// Seconds a resolve or a pull waits before looking at the stop flag.
const WAIT_S: c_double = 0.2;

type Handle = *mut c_void;

/// Where liblsl may be: `MESHGAZE_LSL_LIB`, the loader's own search, then `pylsl`'s folder.
fn candidates() -> Vec<PathBuf> {
    let mut c = Vec::new();
    if let Some(p) = std::env::var_os("MESHGAZE_LSL_LIB") {
        c.push(PathBuf::from(p));
    }
    c.extend(["liblsl.so", "liblsl.so.2", "liblsl.dylib", "lsl.dll"].map(PathBuf::from));
    let python = std::env::var_os("MESHGAZE_PYTHON").unwrap_or_else(|| "python3".into());
    let found = std::process::Command::new(python)
        .args([
            "-c",
            "import os, pylsl; print(os.path.dirname(pylsl.__file__))",
        ])
        .stderr(std::process::Stdio::null())
        .output();
    if let Ok(o) = found {
        let dir = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
        if o.status.success() {
            c.extend(["lib/liblsl.so", "lib/liblsl.dylib", "lib/lsl.dll"].map(|f| dir.join(f)));
        }
    }
    c
}

/// Loads liblsl, or says how to get it.
pub fn load() -> Result<Library> {
    let tried = candidates();
    for p in &tried {
        // SAFETY: loading liblsl runs its initializers, which have no preconditions.
        if let Ok(lib) = unsafe { Library::new(p) } {
            return Ok(lib);
        }
    }
    bail!(
        "--lsl needs liblsl, which was not found (tried {}): install it with `pip install pylsl` \
         (its wheel ships liblsl), or set MESHGAZE_LSL_LIB to the path of liblsl.so",
        tried
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The liblsl functions the inlet uses.
struct Api<'a> {
    resolve_byprop: Symbol<
        'a,
        unsafe extern "C" fn(
            *mut Handle,
            u32,
            *const c_char,
            *const c_char,
            c_int,
            c_double,
        ) -> c_int,
    >,
    channel_count: Symbol<'a, unsafe extern "C" fn(Handle) -> c_int>,
    channel_format: Symbol<'a, unsafe extern "C" fn(Handle) -> c_int>,
    create_inlet: Symbol<'a, unsafe extern "C" fn(Handle, c_int, c_int, c_int) -> Handle>,
    destroy_streaminfo: Symbol<'a, unsafe extern "C" fn(Handle)>,
    pull_sample_str: Symbol<
        'a,
        unsafe extern "C" fn(Handle, *mut *mut c_char, c_int, c_double, *mut c_int) -> c_double,
    >,
    destroy_string: Symbol<'a, unsafe extern "C" fn(*mut c_char)>,
    destroy_inlet: Symbol<'a, unsafe extern "C" fn(Handle)>,
}

impl<'a> Api<'a> {
    fn new(lib: &'a Library) -> Result<Api<'a>> {
        // SAFETY: each symbol is declared with liblsl's C signature (lsl_c.h, liblsl 1.13+).
        unsafe {
            Ok(Api {
                resolve_byprop: lib.get(b"lsl_resolve_byprop\0")?,
                channel_count: lib.get(b"lsl_get_channel_count\0")?,
                channel_format: lib.get(b"lsl_get_channel_format\0")?,
                create_inlet: lib.get(b"lsl_create_inlet\0")?,
                destroy_streaminfo: lib.get(b"lsl_destroy_streaminfo\0")?,
                pull_sample_str: lib.get(b"lsl_pull_sample_str\0")?,
                destroy_string: lib.get(b"lsl_destroy_string\0")?,
                destroy_inlet: lib.get(b"lsl_destroy_inlet\0")?,
            })
        }
    }
}

/// Loads liblsl (an error here stops the command before anything listens) and pulls from the
/// stream named `name` on a thread of its own until `stop`.
pub fn start(name: &str, events: Events, stop: Arc<AtomicBool>) -> Result<JoinHandle<()>> {
    let lib = load()?;
    Api::new(&lib).context("liblsl lacks a function meshgaze needs")?;
    let name = CString::new(name).context("an LSL stream name without NUL bytes")?;
    let handle = std::thread::Builder::new()
        .name("meshgaze-live-lsl".into())
        .spawn(move || {
            if let Err(e) = pull(&lib, &name, &events, &stop) {
                eprintln!("warning: LSL inlet stopped: {e:#}");
            }
        })?;
    Ok(handle)
}

/// Resolves the stream (waiting until it appears) and forwards every sample.
fn pull(lib: &Library, name: &CStr, events: &Events, stop: &AtomicBool) -> Result<()> {
    let api = Api::new(lib)?;
    let mut info: Handle = std::ptr::null_mut();
    // SAFETY: one slot for one stream info; the strings are NUL-terminated.
    while unsafe { (api.resolve_byprop)(&mut info, 1, c"name".as_ptr(), name.as_ptr(), 1, WAIT_S) }
        < 1
    {
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
    }
    // SAFETY: `info` was filled by the resolve above.
    let (channels, format) = unsafe { ((api.channel_count)(info), (api.channel_format)(info)) };
    if channels != 1 || format != CFT_STRING {
        // SAFETY: `info` is ours to destroy.
        unsafe { (api.destroy_streaminfo)(info) };
        bail!(
            "LSL stream {name:?} has {channels} channels of format {format}: meshgaze reads a \
             string stream of one channel, one CSV row per sample (docs/formats.md)"
        );
    }
    // SAFETY: a valid info; default buffer lengths; recover lost connections.
    let inlet = unsafe { (api.create_inlet)(info, 360, 0, 1) };
    // SAFETY: the inlet holds its own copy of the info.
    unsafe { (api.destroy_streaminfo)(info) };
    if inlet.is_null() {
        bail!("liblsl could not open an inlet on {name:?}");
    }
    let mut peer = Peer::default();
    while !stop.load(Ordering::Relaxed) {
        let mut text: *mut c_char = std::ptr::null_mut();
        let mut ec: c_int = 0;
        // SAFETY: one string slot for a one-channel stream; liblsl allocates the string.
        let ts = unsafe { (api.pull_sample_str)(inlet, &mut text, 1, WAIT_S, &mut ec) };
        if ec != 0 || ts == 0.0 || text.is_null() {
            continue;
        }
        let received = Instant::now();
        // SAFETY: liblsl returned a NUL-terminated string, freed right after the copy.
        let bytes = unsafe { CStr::from_ptr(text) }.to_bytes().to_vec();
        unsafe { (api.destroy_string)(text) };
        let event = match peer.decode(&bytes) {
            Ok(samples) if samples.is_empty() => continue,
            Ok(samples) => Event::Samples(samples, received),
            Err(why) => Event::Malformed(why, "lsl"),
        };
        if events.send(event).is_err() {
            break;
        }
    }
    // SAFETY: the inlet is ours and no longer used.
    unsafe { (api.destroy_inlet)(inlet) };
    Ok(())
}
