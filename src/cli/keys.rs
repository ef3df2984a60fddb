//! `keys`: API keys on a running server (admin), or directly on a database file to
//! bootstrap the first admin key.

use std::path::{Path, PathBuf};

use super::table::Table;
use super::{rpc, ClientArgs, Error};
use crate::auth::{Authenticator, NewKey, Role};
use crate::wire::pb;

#[derive(clap::Args, Debug)]
pub struct KeysArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// Work on this database file directly instead of a server (to create the
    /// first admin key; a running server picks the change up within seconds).
    #[arg(long, global = true)]
    pub db: Option<PathBuf>,
    #[command(subcommand)]
    pub action: KeysAction,
}

#[derive(clap::Subcommand, Debug)]
pub enum KeysAction {
    /// Create a key and print its secret (shown once).
    Create {
        /// Who or what the key is for.
        #[arg(long)]
        name: String,
        /// robot, viewer or admin.
        #[arg(long)]
        role: String,
        /// For robot keys: the robot id it may write as.
        #[arg(long)]
        robot: Option<String>,
        /// Expiry as RFC 3339, e.g. 2027-06-30T00:00:00Z.
        #[arg(long)]
        expires_at: Option<String>,
    },
    /// List keys (never secrets).
    List,
    /// Revoke a key by id.
    Revoke {
        /// The key's id (as `keys list` shows it; not its secret).
        key_id: String,
    },
}

fn key_row(t: &mut Table, k: &pb::ApiKey) {
    let state = if !k.revoked_at.is_empty() {
        "revoked".to_string()
    } else if !k.expires_at.is_empty() {
        format!("expires {}", k.expires_at)
    } else {
        "active".to_string()
    };
    t.row([
        k.key_id.clone(),
        k.name.clone(),
        k.role.clone(),
        k.robot_id.clone(),
        k.created_at.clone(),
        state,
    ]);
}

fn key_table() -> Table {
    Table::new(["key", "name", "role", "robot", "created", "state"])
}

fn print_secret(key: &pb::ApiKey, secret: &str) {
    println!("created {} key {} ({})", key.role, key.key_id, key.name);
    println!("secret (shown once, store it now):");
    println!("{secret}");
}

pub async fn keys(a: KeysArgs) -> Result<(), Error> {
    if let Some(db) = &a.db {
        let store = crate::store::Store::open(db).await?;
        let auth = Authenticator::load(store.clone(), false).await?;
        let result = keys_offline(&auth, a.action).await;
        store.close().await;
        return result;
    }
    let mut c = a.client.connect().await?;
    match a.action {
        KeysAction::Create {
            name,
            role,
            robot,
            expires_at,
        } => {
            let r = rpc(c
                .admin
                .create_api_key(pb::CreateApiKeyRequest {
                    name,
                    role,
                    robot_id: robot.unwrap_or_default(),
                    expires_at: expires_at.unwrap_or_default(),
                })
                .await)?;
            print_secret(&r.key.unwrap_or_default(), &r.secret);
        }
        KeysAction::List => {
            let r = rpc(c.admin.list_api_keys(pb::ListApiKeysRequest {}).await)?;
            let mut t = key_table();
            r.keys.iter().for_each(|k| key_row(&mut t, k));
            print!("{}", t.render());
        }
        KeysAction::Revoke { key_id } => {
            let k = rpc(c
                .admin
                .revoke_api_key(pb::RevokeApiKeyRequest { key_id })
                .await)?;
            println!("revoked {} ({})", k.key_id, k.name);
        }
    }
    Ok(())
}

async fn keys_offline(auth: &Authenticator, action: KeysAction) -> Result<(), Error> {
    match action {
        KeysAction::Create {
            name,
            role,
            robot,
            expires_at,
        } => {
            let new = NewKey::parse(
                &name,
                &role,
                robot.as_deref().unwrap_or(""),
                expires_at.as_deref().unwrap_or(""),
            )?;
            let (key, secret) = auth.create_key(new).await?;
            print_secret(&crate::api::admin::api_key(&key), &secret);
        }
        KeysAction::List => {
            let mut t = key_table();
            for k in auth.list_keys().await? {
                key_row(&mut t, &crate::api::admin::api_key(&k));
            }
            print!("{}", t.render());
        }
        KeysAction::Revoke { key_id } => {
            let k = auth.revoke_key(&key_id).await?;
            println!("revoked {} ({})", k.key_id, k.name);
        }
    }
    Ok(())
}

/// A key for tests and the demo without going through the CLI parser.
pub async fn create_key_on(
    db: &Path,
    name: &str,
    role: Role,
    robot: Option<&str>,
) -> Result<String, Error> {
    let store = crate::store::Store::open(db).await?;
    let auth = Authenticator::load(store.clone(), false).await?;
    let (_, secret) = auth
        .create_key(NewKey {
            name: name.into(),
            role,
            robot_id: robot.map(str::to_string),
            expires_at_ms: None,
        })
        .await?;
    store.close().await;
    Ok(secret)
}
