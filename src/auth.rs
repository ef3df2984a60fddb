//! API keys and roles, shared by both transports.
//!
//! A key is `lmk_<key id>_<secret>`: the id (public, logged) finds the row, the
//! secret (256 random bits) is checked against its stored SHA-256 in constant
//! time. Roles are ordered: `viewer` reads, `robot` also writes observations but
//! only under its own robot id, `admin` does everything (delete, rebuild,
//! backup, import, keys). Which role an operation needs is decided here, once,
//! in the [`Operation`] table; the transports authenticate the caller and ask
//! [`Principal::authorize`] before they run an operation.

mod operation;

pub use operation::Operation;

use std::collections::HashMap;
use std::future::Future;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, RwLock};

use sha2::{Digest, Sha256};

use crate::domain;
use crate::registry::{ProvenanceInput, RegistryError};
use crate::store::{KeyRow, Store};

const KEY_PREFIX: &str = "lmk_";

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    Viewer,
    Robot,
    Admin,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Viewer => "viewer",
            Role::Robot => "robot",
            Role::Admin => "admin",
        }
    }

    pub fn parse(field: &str, s: &str) -> Result<Role, RegistryError> {
        match s {
            "viewer" => Ok(Role::Viewer),
            "robot" => Ok(Role::Robot),
            "admin" => Ok(Role::Admin),
            other => Err(RegistryError::invalid(
                field,
                format!("`{other}`: expected robot, viewer or admin"),
            )),
        }
    }
}

fn no_credential() -> RegistryError {
    RegistryError::Unauthenticated("an API key is required (Authorization: Bearer <key>)".into())
}

/// Who is calling.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Principal {
    /// The key's public id; `None` for the local and anonymous callers.
    pub key_id: Option<String>,
    pub name: String,
    /// `None`: no credential on a server that requires one.
    pub role: Option<Role>,
    /// For robot keys: the only robot id this caller may write as.
    pub robot_id: Option<String>,
}

impl Principal {
    /// A caller on a loopback-only server without keys: trusted like an admin.
    pub fn local() -> Self {
        Self {
            key_id: None,
            name: "local".into(),
            role: Some(Role::Admin),
            robot_id: None,
        }
    }

    /// No credential where one is required: may call nothing but health checks.
    pub fn anonymous() -> Self {
        Self {
            key_id: None,
            name: "anonymous".into(),
            role: None,
            robot_id: None,
        }
    }

    /// May this caller run `operation`?
    pub fn authorize(&self, operation: Operation) -> Result<(), RegistryError> {
        let Some(needed) = operation.required_role() else {
            return Ok(());
        };
        match self.role {
            None => Err(no_credential()),
            Some(role) if role >= needed => Ok(()),
            Some(role) => Err(RegistryError::denied(
                "role",
                format!(
                    "{} needs the {} role; this key has {}",
                    operation.name(),
                    needed.as_str(),
                    role.as_str()
                ),
            )),
        }
    }

    /// A robot key writes only its own provenance; an omitted robot id is
    /// filled in from the key.
    pub fn claim(&self, mut provenance: ProvenanceInput) -> Result<ProvenanceInput, RegistryError> {
        provenance.robot_id = self.claim_robot(&provenance.robot_id)?;
        Ok(provenance)
    }

    /// The robot id a write is made as: a robot key's own when `robot_id` is
    /// empty, and only its own; anything for other roles.
    pub fn claim_robot(&self, robot_id: &str) -> Result<String, RegistryError> {
        let (Some(Role::Robot), Some(own)) = (self.role, &self.robot_id) else {
            return Ok(robot_id.to_string());
        };
        if robot_id.is_empty() || robot_id == own {
            return Ok(own.clone());
        }
        Err(RegistryError::denied(
            "robot_id",
            format!("robot_id: this key belongs to robot `{own}` and cannot write as `{robot_id}`"),
        ))
    }
}

/// What a caller learns about itself (`whoami` on both transports).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WhoAmI {
    pub role: Role,
    pub key_id: Option<String>,
    pub robot_id: Option<String>,
    /// False while the server has no keys and serves loopback callers as admin.
    pub auth_required: bool,
}

impl Principal {
    /// The caller as `whoami` reports it (the anonymous caller is refused).
    pub fn whoami(&self, auth_required: bool) -> Result<WhoAmI, RegistryError> {
        Ok(WhoAmI {
            role: self.role.ok_or_else(no_credential)?,
            key_id: self.key_id.clone(),
            robot_id: self.robot_id.clone(),
            auth_required,
        })
    }
}

/// A key as shown to admins (never the secret or its hash).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyInfo {
    pub key_id: String,
    pub name: String,
    pub role: Role,
    pub robot_id: Option<String>,
    pub created_at_ms: i64,
    pub expires_at_ms: Option<i64>,
    pub revoked_at_ms: Option<i64>,
}

impl KeyInfo {
    fn of(row: &KeyRow) -> Result<Self, RegistryError> {
        Ok(Self {
            key_id: row.key_id.clone(),
            name: row.name.clone(),
            role: Role::parse("role", &row.role).map_err(|_| {
                RegistryError::internal(std::io::Error::other(format!(
                    "api_keys/{}: unknown role {}",
                    row.key_id, row.role
                )))
            })?,
            robot_id: row.robot_id.clone(),
            created_at_ms: row.created_at_ms,
            expires_at_ms: row.expires_at_ms,
            revoked_at_ms: row.revoked_at_ms,
        })
    }

    fn active(&self, now_ms: i64) -> bool {
        self.usable(now_ms).is_ok()
    }

    /// Why the key no longer lets anyone in, if it does not.
    fn usable(&self, now_ms: i64) -> Result<(), &'static str> {
        if self.revoked_at_ms.is_some() {
            Err("was revoked")
        } else if self.expires_at_ms.is_some_and(|t| t <= now_ms) {
            Err("has expired")
        } else {
            Ok(())
        }
    }
}

/// What a new key is for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewKey {
    pub name: String,
    pub role: Role,
    pub robot_id: Option<String>,
    pub expires_at_ms: Option<i64>,
}

impl NewKey {
    /// A key request as the transports and the CLI carry it (strings, empty =
    /// absent), validated once.
    pub fn parse(
        name: &str,
        role: &str,
        robot_id: &str,
        expires_at: &str,
    ) -> Result<NewKey, RegistryError> {
        let expires_at_ms =
            match expires_at.trim() {
                "" => None,
                t => Some(domain::parse_time(t).ok_or_else(|| {
                    RegistryError::invalid("expires_at", "must be an RFC 3339 time")
                })?),
            };
        Ok(NewKey {
            name: name.to_string(),
            role: Role::parse("role", role)?,
            robot_id: (!robot_id.trim().is_empty()).then(|| robot_id.to_string()),
            expires_at_ms,
        })
    }
}

struct Entry {
    info: KeyInfo,
    secret_sha256: [u8; 32],
}

/// Checks credentials against the keys in the database, kept in memory so that
/// authenticating never touches SQLite.
pub struct Authenticator {
    store: Store,
    keys: RwLock<HashMap<String, Entry>>,
    /// Once true, stays true: a server that ever had a key, was told to require
    /// keys, or listens beyond loopback never falls back to open access.
    required: AtomicBool,
    /// Ticks after every reload, so long-lived feeds re-check their caller's key.
    changed: tokio::sync::watch::Sender<()>,
    /// When the last reload began reading (ms): what it read is at least that new.
    loaded_at_ms: std::sync::atomic::AtomicI64,
    /// One reload at a time for [`Authenticator::refresh_before`].
    reloading: tokio::sync::Mutex<()>,
}

fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

/// Equal-length comparison whose time does not depend on where bytes differ.
fn constant_time_eq(a: &[u8; 32], b: &[u8; 32]) -> bool {
    let diff = a
        .iter()
        .zip(b)
        .fold(0u8, |acc, (x, y)| acc | std::hint::black_box(x ^ y));
    std::hint::black_box(diff) == 0
}

fn random_hex(bytes: usize) -> Result<String, RegistryError> {
    let mut buf = vec![0u8; bytes];
    getrandom::fill(&mut buf).map_err(|e| RegistryError::internal(std::io::Error::other(e)))?;
    Ok(buf.iter().map(|b| format!("{b:02x}")).collect())
}

fn store_error(e: crate::store::StoreError) -> RegistryError {
    RegistryError::internal(e)
}

impl Authenticator {
    pub async fn load(store: Store, require_keys: bool) -> Result<Arc<Self>, RegistryError> {
        let auth = Arc::new(Self {
            store,
            keys: RwLock::new(HashMap::new()),
            required: AtomicBool::new(require_keys),
            changed: tokio::sync::watch::channel(()).0,
            loaded_at_ms: std::sync::atomic::AtomicI64::new(i64::MIN),
            reloading: tokio::sync::Mutex::new(()),
        });
        auth.reload().await?;
        Ok(auth)
    }

    /// Re-read the keys (picks up keys created or revoked by another process,
    /// e.g. `keys create --db`).
    pub async fn reload(&self) -> Result<(), RegistryError> {
        let started = domain::now_ms();
        let rows = self.store.keys().await.map_err(store_error)?;
        let mut map = HashMap::with_capacity(rows.len());
        for row in &rows {
            map.insert(
                row.key_id.clone(),
                Entry {
                    info: KeyInfo::of(row)?,
                    secret_sha256: row.secret_sha256,
                },
            );
        }
        if !map.is_empty() {
            self.required.store(true, Ordering::SeqCst);
        }
        {
            // a slower reload that began earlier must not undo a newer one
            let mut keys = self.keys.write().unwrap_or_else(|p| p.into_inner());
            if started >= self.loaded_at_ms.load(Ordering::SeqCst) {
                *keys = map;
                self.loaded_at_ms.store(started, Ordering::SeqCst);
            }
        }
        self.changed.send_replace(());
        Ok(())
    }

    /// Re-read the keys unless the last reload began at or after `at_ms`: a feed
    /// calls it before delivering an event written at `at_ms`, so a key revoked
    /// before that write — by this process, another replica or `keys revoke
    /// --db` — never receives it. Concurrent callers share one reload.
    pub async fn refresh_before(&self, at_ms: i64) -> Result<(), RegistryError> {
        if self.loaded_at_ms.load(Ordering::SeqCst) >= at_ms {
            return Ok(());
        }
        let _one = self.reloading.lock().await;
        if self.loaded_at_ms.load(Ordering::SeqCst) >= at_ms {
            return Ok(());
        }
        self.reload().await
    }

    /// `Err` when the caller's key has stopped working since it was checked
    /// (revoked, expired, deleted); callers without a key always pass.
    pub fn still_valid(&self, caller: &Principal) -> Result<(), RegistryError> {
        let Some(key_id) = &caller.key_id else {
            return Ok(());
        };
        let keys = self.keys.read().unwrap_or_else(|p| p.into_inner());
        let reason = match keys.get(key_id) {
            None => Err("is unknown"),
            Some(entry) => entry.info.usable(domain::now_ms()),
        };
        reason.map_err(|r| RegistryError::Unauthenticated(format!("API key {r}")))
    }

    /// Resolves when the caller's key stops working: at its expiry, or at the
    /// first reload that finds it revoked (a revocation through the API reloads at
    /// once; one made on the database file by another process within
    /// `auth.reload_secs`). Never for callers without a key. Long-lived feeds end
    /// with it, so that revoking a key takes effect on them too.
    pub fn key_ends(
        self: &Arc<Self>,
        caller: &Principal,
    ) -> impl Future<Output = ()> + Send + 'static {
        let auth = Arc::clone(self);
        let key_id = caller.key_id.clone();
        let mut changed = self.changed.subscribe();
        async move {
            if key_id.is_none() {
                return std::future::pending().await;
            }
            let probe = Principal {
                key_id,
                ..Principal::anonymous()
            };
            loop {
                if auth.still_valid(&probe).is_err() {
                    return;
                }
                let expires_in = probe
                    .key_id
                    .as_deref()
                    .and_then(|id| {
                        auth.keys
                            .read()
                            .unwrap_or_else(|p| p.into_inner())
                            .get(id)?
                            .info
                            .expires_at_ms
                    })
                    .map(
                        |t| std::time::Duration::from_millis((t - domain::now_ms()).max(0) as u64),
                    );
                let expiry = async {
                    match expires_in {
                        Some(d) => tokio::time::sleep(d).await,
                        None => std::future::pending().await,
                    }
                };
                tokio::select! {
                    changed = changed.changed() => if changed.is_err() { return },
                    () = expiry => {}
                }
            }
        }
    }

    pub fn require(&self) {
        self.required.store(true, Ordering::SeqCst);
    }

    pub fn required(&self) -> bool {
        self.required.load(Ordering::SeqCst)
    }

    /// Keys that would let someone in now.
    pub fn active_keys(&self) -> usize {
        let now = domain::now_ms();
        let keys = self.keys.read().unwrap_or_else(|p| p.into_inner());
        keys.values().filter(|e| e.info.active(now)).count()
    }

    /// The caller behind an optional credential (`peer` is for the log only).
    pub fn authenticate(
        &self,
        credential: Option<&str>,
        peer: Option<std::net::SocketAddr>,
    ) -> Result<Principal, RegistryError> {
        let Some(credential) = credential else {
            return Ok(if self.required() {
                Principal::anonymous()
            } else {
                Principal::local()
            });
        };
        let refuse = |key_id: &str, reason: &'static str| {
            // The key id is public; the secret never reaches the log.
            tracing::warn!(key_id, peer = ?peer, reason, "authentication failed");
            Err(RegistryError::Unauthenticated(format!("API key {reason}")))
        };
        let Some((key_id, secret)) = credential
            .strip_prefix(KEY_PREFIX)
            .and_then(|rest| rest.split_once('_'))
        else {
            return refuse("-", "is malformed");
        };
        let presented = sha256(secret.as_bytes());
        let keys = self.keys.read().unwrap_or_else(|p| p.into_inner());
        let Some(entry) = keys.get(key_id) else {
            return refuse(key_id, "is unknown");
        };
        if !constant_time_eq(&presented, &entry.secret_sha256) {
            return refuse(key_id, "is wrong");
        }
        if let Err(reason) = entry.info.usable(domain::now_ms()) {
            return refuse(key_id, reason);
        }
        Ok(Principal {
            key_id: Some(entry.info.key_id.clone()),
            name: entry.info.name.clone(),
            role: Some(entry.info.role),
            robot_id: entry.info.robot_id.clone(),
        })
    }

    /// Create a key; the returned secret is shown once and never stored.
    pub async fn create_key(&self, new: NewKey) -> Result<(KeyInfo, String), RegistryError> {
        let name = new.name.trim();
        if name.is_empty() || name.len() > 200 {
            return Err(RegistryError::invalid(
                "name",
                "must be 1 to 200 characters",
            ));
        }
        let robot_id = match (new.role, new.robot_id.as_deref().map(str::trim)) {
            (Role::Robot, Some(id)) if !id.is_empty() => Some(id.to_string()),
            (Role::Robot, _) => {
                return Err(RegistryError::invalid(
                    "robot_id",
                    "a robot key needs the robot id it may write as",
                ))
            }
            (_, Some(id)) if !id.is_empty() => {
                return Err(RegistryError::invalid(
                    "robot_id",
                    "only robot keys are bound to a robot id",
                ))
            }
            _ => None,
        };
        let now = domain::now_ms();
        if new.expires_at_ms.is_some_and(|t| t <= now) {
            return Err(RegistryError::invalid("expires_at", "is in the past"));
        }
        let key_id = random_hex(8)?;
        let secret = random_hex(32)?;
        let row = KeyRow {
            key_id: key_id.clone(),
            name: name.to_string(),
            role: new.role.as_str().to_string(),
            robot_id,
            secret_sha256: sha256(secret.as_bytes()),
            created_at_ms: now,
            expires_at_ms: new.expires_at_ms,
            revoked_at_ms: None,
        };
        self.store.insert_key(&row).await.map_err(store_error)?;
        self.reload().await?;
        let info = KeyInfo::of(&row)?;
        tracing::info!(key_id, role = new.role.as_str(), name, "API key created");
        Ok((info, format!("{KEY_PREFIX}{key_id}_{secret}")))
    }

    pub async fn list_keys(&self) -> Result<Vec<KeyInfo>, RegistryError> {
        let rows = self.store.keys().await.map_err(store_error)?;
        rows.iter().map(KeyInfo::of).collect()
    }

    pub async fn revoke_key(&self, key_id: &str) -> Result<KeyInfo, RegistryError> {
        if !self
            .store
            .revoke_key(key_id, domain::now_ms())
            .await
            .map_err(store_error)?
        {
            return Err(RegistryError::NotFound {
                what: "API key",
                id: key_id.to_string(),
            });
        }
        self.reload().await?;
        tracing::info!(key_id, "API key revoked");
        let keys = self.keys.read().unwrap_or_else(|p| p.into_inner());
        Ok(keys
            .get(key_id)
            .map(|e| e.info.clone())
            .expect("revoked key was just reloaded"))
    }
}

/// The credential in request headers or gRPC metadata (`header` looks one up):
/// `authorization: Bearer <key>` (the scheme in any case, RFC 7235 §2.1), or
/// `x-api-key: <key>`.
///
/// Decision: `authorization` must name the Bearer scheme. A bare key there (or
/// another scheme) is refused with a message saying what to send, rather than
/// guessed at: one spelling per header, so a proxy or a log scrubber that knows
/// the scheme sees every key. `x-api-key` carries the bare key.
pub fn credential<'a>(
    header: impl Fn(&str) -> Option<&'a str>,
) -> Result<Option<&'a str>, RegistryError> {
    if let Some(v) = header("authorization") {
        let v = v.trim();
        return match v.split_once(|c: char| c.is_ascii_whitespace()) {
            Some((scheme, key)) if scheme.eq_ignore_ascii_case("bearer") => Ok(Some(key.trim())),
            _ => Err(RegistryError::Unauthenticated(
                "authorization: send `Bearer <key>` (or the key alone in x-api-key)".into(),
            )),
        };
    }
    Ok(header("x-api-key").map(str::trim))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_are_ordered_and_operations_need_theirs() {
        assert!(Role::Admin > Role::Robot && Role::Robot > Role::Viewer);
        assert_eq!(Operation::Query.required_role(), Some(Role::Viewer));
        assert_eq!(Operation::IngestFrame.required_role(), Some(Role::Robot));
        assert_eq!(Operation::DeleteLandmark.required_role(), Some(Role::Admin));
        assert_eq!(Operation::Healthz.required_role(), None);
        Principal::anonymous()
            .authorize(Operation::Healthz)
            .unwrap();
    }

    #[test]
    fn bearer_is_case_insensitive_and_bare_keys_are_refused_in_authorization() {
        let from =
            |name: &'static str, value: &'static str| move |h: &str| (h == name).then_some(value);
        for ok in [
            "Bearer lmk_a_b",
            "bearer lmk_a_b",
            "BEARER   lmk_a_b ",
            "bEaReR\tlmk_a_b",
        ] {
            assert_eq!(
                credential(from("authorization", ok)).unwrap(),
                Some("lmk_a_b"),
                "{ok}"
            );
        }
        for bad in ["lmk_a_b", "Basic bG1r", "Bearer", "Bearerlmk_a_b"] {
            assert!(
                matches!(
                    credential(from("authorization", bad)),
                    Err(RegistryError::Unauthenticated(_))
                ),
                "{bad}"
            );
        }
        assert_eq!(
            credential(from("x-api-key", " lmk_a_b ")).unwrap(),
            Some("lmk_a_b")
        );
        assert_eq!(credential(|_| None).unwrap(), None);
    }

    #[test]
    fn constant_time_eq_compares_all_bytes() {
        let a = [7u8; 32];
        let mut b = a;
        assert!(constant_time_eq(&a, &b));
        b[31] ^= 1;
        assert!(!constant_time_eq(&a, &b));
    }

    #[test]
    fn robot_keys_claim_only_their_own_provenance() {
        let robot = Principal {
            key_id: Some("k".into()),
            name: "a".into(),
            role: Some(Role::Robot),
            robot_id: Some("robot_a".into()),
        };
        let p = robot.claim(ProvenanceInput::default()).unwrap();
        assert_eq!(p.robot_id, "robot_a", "filled in from the key");
        let other = ProvenanceInput {
            robot_id: "robot_b".into(),
            ..p
        };
        assert!(matches!(
            robot.claim(other.clone()),
            Err(RegistryError::PermissionDenied { .. })
        ));
        Principal::local().claim(other).unwrap();
        assert!(matches!(
            Principal::anonymous().authorize(Operation::Query),
            Err(RegistryError::Unauthenticated(_))
        ));
        assert!(matches!(
            robot.authorize(Operation::Backup),
            Err(RegistryError::PermissionDenied { .. })
        ));
        robot.authorize(Operation::IngestFrame).unwrap();
    }
}
