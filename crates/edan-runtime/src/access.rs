//! Who may command the robot. iceoryx2 0.10 creates its shared-memory and socket files so
//! that any local user can open them (it has no per-service access rights), so a service
//! being reachable proves nothing. Each daemon therefore writes a fresh 32-byte secret to a
//! key file in the user's runtime directory ([`runtime_dir`]) that only its own user (and,
//! optionally, one group: `daemon.access_group`) can read,
//! as X11's and Jupyter's cookies do. Every request and every teleop frame carries a nonce
//! (the sender's clock, ns) and a BLAKE3 keyed MAC over its bytes and the nonce; the daemon
//! accepts it only with a valid MAC, a nonce within ±10 s of its own clock, and a nonce it
//! has not accepted before: it remembers the last 1024 accepted nonces, and refuses every
//! nonce at or below the largest one it has forgotten, so that no signed message is ever
//! accepted twice, however long after its capture it comes back (within its 10 s validity or
//! not). Teleop's 50 frames a second keep about 20 s remembered; a message is signed the
//! moment it is sent, so a genuine one is never that old. Another user can read the payloads
//! in shared memory, but cannot forge or replay a command. Rejected messages are counted.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Bytes of the secret and of a MAC.
pub const KEY_LEN: usize = 32;

/// The directory of a user's runtime files (the daemons' keys, iceoryx2's own tree):
/// `$EDAN_RUNTIME_DIR` when set (a service shared with a group: `/run/edan`), else
/// `$XDG_RUNTIME_DIR/edan` (the login session's private directory), else `/tmp/edan-<uid>`.
/// Each user's daemons and clients meet there, so several users' daemons coexist on one
/// machine, on the same namespace names too.
pub fn runtime_dir() -> PathBuf {
    let abs = |v: std::ffi::OsString| Some(PathBuf::from(v)).filter(|p| p.is_absolute());
    if let Some(d) = std::env::var_os("EDAN_RUNTIME_DIR").and_then(abs) {
        return d;
    }
    if let Some(d) = std::env::var_os("XDG_RUNTIME_DIR").and_then(abs) {
        return d.join("edan");
    }
    // SAFETY: geteuid has no preconditions.
    PathBuf::from(format!("/tmp/edan-{}", unsafe { libc::geteuid() }))
}

/// Where the runtime directory came from, for error messages.
pub fn runtime_dir_origin() -> &'static str {
    if std::env::var_os("EDAN_RUNTIME_DIR").is_some() {
        "EDAN_RUNTIME_DIR"
    } else if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        "XDG_RUNTIME_DIR/edan; EDAN_RUNTIME_DIR overrides it"
    } else {
        "neither EDAN_RUNTIME_DIR nor XDG_RUNTIME_DIR is set"
    }
}

/// The key file of the daemon on namespace `ns`: `<runtime_dir>/<ns>.key`.
pub fn key_path(ns: &str) -> PathBuf {
    runtime_dir().join(format!("{ns}.key"))
}

fn now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// A fresh secret from the kernel's generator.
fn denied(path: impl AsRef<Path>, what: impl std::fmt::Display) -> crate::Error {
    crate::Error::Access { path: path.as_ref().display().to_string(), what: what.to_string() }
}

fn fresh_secret() -> crate::Result<[u8; KEY_LEN]> {
    use std::io::Read;
    let mut k = [0u8; KEY_LEN];
    std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut k)).map_err(|e| denied("/dev/urandom", e))?;
    Ok(k)
}

fn group_id(name: &str) -> crate::Result<u32> {
    let c = std::ffi::CString::new(name).map_err(|_| denied("daemon.access_group", format!("{name:?}: not a group name")))?;
    // SAFETY: getgrnam reads a NUL-terminated name; the result is read before any other call.
    let g = unsafe { libc::getgrnam(c.as_ptr()) };
    if g.is_null() {
        return Err(denied("daemon.access_group", format!("{name:?}: no such group")));
    }
    // SAFETY: non-null pointer from getgrnam.
    Ok(unsafe { (*g).gr_gid })
}

/// Create the daemon's key file for `ns` (mode 0600, or 0640 with `group`), replacing an
/// older one of this user; refuse a directory or file another user controls.
pub fn create_key(ns: &str, group: Option<&str>) -> crate::Result<(PathBuf, [u8; KEY_LEN])> {
    use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
    let path = key_path(ns);
    let dir = path.parent().unwrap_or(Path::new("/tmp"));
    let uid = unsafe { libc::geteuid() };
    if !dir.exists() {
        std::fs::create_dir_all(dir).map_err(|e| denied(dir, e))?;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).map_err(|e| denied(dir, e))?;
    }
    let md = std::fs::metadata(dir).map_err(|e| denied(dir, e))?;
    if (md.uid() != uid && md.uid() != 0) || md.mode() & 0o022 != 0 && md.mode() & 0o1000 == 0 {
        return Err(denied(
            dir,
            format!(
                "owned by uid {} or writable by others: the runtime directory must be this user's ({}; set EDAN_RUNTIME_DIR to another)",
                md.uid(),
                runtime_dir_origin()
            ),
        ));
    }
    if let Ok(old) = std::fs::symlink_metadata(&path) {
        if old.uid() != uid {
            return Err(denied(&path, format!("owned by uid {}, not this user: remove it", old.uid())));
        }
        std::fs::remove_file(&path).map_err(|e| denied(&path, e))?;
    }
    let key = fresh_secret()?;
    let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(&path).map_err(|e| denied(&path, e))?;
    if let Some(g) = group {
        let gid = group_id(g)?;
        let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).map_err(|_| denied(&path, "a NUL byte in the path"))?;
        // SAFETY: a NUL-terminated path; -1 keeps the owner.
        if unsafe { libc::chown(c.as_ptr(), u32::MAX, gid) } != 0 {
            return Err(denied(&path, format!("chgrp {g}: {}", std::io::Error::last_os_error())));
        }
        f.set_permissions(std::fs::Permissions::from_mode(0o640)).map_err(|e| denied(&path, e))?;
    }
    f.write_all(&key).map_err(|e| denied(&path, e))?;
    Ok((path, key))
}

/// Read the key of the daemon on `ns` (a client).
pub fn read_key(ns: &str) -> crate::Result<[u8; KEY_LEN]> {
    let path = key_path(ns);
    let b = std::fs::read(&path).map_err(|e| {
        denied(&path, format!("cannot read the daemon's key: {e} (commanding this robot needs the daemon's user or its access group)"))
    })?;
    b.try_into().map_err(|_| denied(&path, format!("not a key file ({KEY_LEN} bytes expected)")))
}

/// The MAC of `bytes` with `nonce` under `key`.
pub fn mac(key: &[u8; KEY_LEN], nonce: u64, bytes: &[u8]) -> [u8; KEY_LEN] {
    let mut h = blake3::Hasher::new_keyed(key);
    h.update(&nonce.to_le_bytes());
    h.update(bytes);
    *h.finalize().as_bytes()
}

/// A signature: the nonce to send and the MAC of `bytes` with it (zero without a key).
pub fn sign(key: Option<&[u8; KEY_LEN]>, bytes: &[u8]) -> (u64, [u8; KEY_LEN]) {
    let nonce = now_ns();
    (nonce, key.map_or([0; KEY_LEN], |k| mac(k, nonce, bytes)))
}

/// Why a message was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// The MAC does not match (no key, or the wrong one).
    BadMac,
    /// The nonce is outside the ±10 s window.
    Stale,
    /// The nonce was accepted before, or is not newer than the nonces forgotten since.
    Replayed,
}

impl Refusal {
    /// For a reply.
    pub fn text(self) -> &'static str {
        match self {
            Refusal::BadMac => "not authorized: not signed with this daemon's key (who can read it: `edan daemon --help`)",
            Refusal::Stale => "not authorized: the request's time is more than 10 s off the daemon's clock",
            Refusal::Replayed => "not authorized: the request was already received once (replayed)",
        }
    }
}

/// Accepted nonces a [`Verifier`] remembers.
pub const REMEMBERED: usize = 1024;

/// The daemon's checker: the key and the nonces it accepted (fixed size: no allocation).
pub struct Verifier {
    key: [u8; KEY_LEN],
    seen: [u64; REMEMBERED],
    next: usize,
    /// The largest nonce pushed out of `seen`: anything at or below it may have been
    /// accepted and is refused.
    floor: u64,
    /// Messages refused so far.
    pub refused: u64,
}

impl Verifier {
    /// A checker for `key`.
    pub fn new(key: [u8; KEY_LEN]) -> Verifier {
        Verifier { key, seen: [0; REMEMBERED], next: 0, floor: 0, refused: 0 }
    }

    /// Check a message's nonce and MAC over `bytes`; accepted nonces are remembered.
    pub fn check(&mut self, nonce: u64, tag: &[u8; KEY_LEN], bytes: &[u8]) -> Result<(), Refusal> {
        let r = self.check_at(nonce, tag, bytes, now_ns());
        if r.is_err() {
            self.refused += 1;
        }
        r
    }

    fn check_at(&mut self, nonce: u64, tag: &[u8; KEY_LEN], bytes: &[u8], now: u64) -> Result<(), Refusal> {
        let want = mac(&self.key, nonce, bytes);
        // Constant time: every byte compared.
        if want.iter().zip(tag).fold(0u8, |a, (x, y)| a | (x ^ y)) != 0 {
            return Err(Refusal::BadMac);
        }
        if nonce.abs_diff(now) > 10_000_000_000 {
            return Err(Refusal::Stale);
        }
        if nonce <= self.floor || self.seen.contains(&nonce) {
            return Err(Refusal::Replayed);
        }
        self.floor = self.floor.max(self.seen[self.next]);
        self.seen[self.next] = nonce;
        self.next = (self.next + 1) % self.seen.len();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_signed_message_passes_once_and_anything_else_is_refused() {
        let key = [7u8; KEY_LEN];
        let mut v = Verifier::new(key);
        let (n, t) = sign(Some(&key), b"estop");
        assert_eq!(v.check(n, &t, b"estop"), Ok(()));
        assert_eq!(v.check(n, &t, b"estop"), Err(Refusal::Replayed));
        let (n2, t2) = sign(Some(&key), b"estop");
        assert_eq!(v.check(n2, &t2, b"reset"), Err(Refusal::BadMac), "MAC over other bytes");
        let (n3, t3) = sign(Some(&[8u8; KEY_LEN]), b"estop");
        assert_eq!(v.check(n3, &t3, b"estop"), Err(Refusal::BadMac), "another key");
        let (n4, t4) = sign(None, b"estop");
        assert_eq!(v.check(n4, &t4, b"estop"), Err(Refusal::BadMac), "no key");
        let old = n - 11_000_000_000;
        assert_eq!(v.check(old, &mac(&key, old, b"x"), b"x"), Err(Refusal::Stale));
        assert_eq!(v.refused, 5);
    }

    #[test]
    fn a_captured_frame_is_refused_however_many_frames_came_after_it() {
        // Teleop at 50 Hz: a frame captured, then 2000 more (40 s of frames, compressed into
        // one second here so that every one is within the clock window), then the captured
        // one again, still inside its own 10 s validity.
        let key = [9u8; KEY_LEN];
        let mut v = Verifier::new(key);
        let now = 1_000_000_000_000u64;
        let captured = now;
        assert_eq!(v.check_at(captured, &mac(&key, captured, b"frame"), b"frame", now), Ok(()));
        for k in 1..=2000u64 {
            let n = now + k * 500_000;
            assert_eq!(v.check_at(n, &mac(&key, n, b"frame"), b"frame", n), Ok(()), "frame {k}");
            if k == 300 || k == 2000 {
                let t = n + 1;
                assert_eq!(v.check_at(captured, &mac(&key, captured, b"frame"), b"frame", t), Err(Refusal::Replayed), "after {k}");
            }
        }
        // Out of order but new (two senders): still accepted.
        let a = now + 2000 * 500_000 + 10_000;
        let b = a - 5_000;
        assert_eq!(v.check_at(a, &mac(&key, a, b"x"), b"x", a), Ok(()));
        assert_eq!(v.check_at(b, &mac(&key, b, b"x"), b"x", a), Ok(()));
    }
}
