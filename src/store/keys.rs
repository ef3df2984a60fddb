//! API key rows (only hashes of the secrets are stored).

use super::columns::Columns;
use super::{Result, Store};

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyRow {
    pub key_id: String,
    pub name: String,
    pub role: String,
    pub robot_id: Option<String>,
    pub secret_sha256: [u8; 32],
    pub created_at_ms: i64,
    pub expires_at_ms: Option<i64>,
    pub revoked_at_ms: Option<i64>,
}

impl Store {
    pub async fn insert_key(&self, key: &KeyRow) -> Result<()> {
        sqlx::query(
            "INSERT INTO api_keys (key_id, name, role, robot_id, secret_sha256, created_at, expires_at, revoked_at) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
        )
        .bind(&key.key_id)
        .bind(&key.name)
        .bind(&key.role)
        .bind(&key.robot_id)
        .bind(key.secret_sha256.as_slice())
        .bind(key.created_at_ms)
        .bind(key.expires_at_ms)
        .bind(key.revoked_at_ms)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Every key, revoked and expired ones included, oldest first.
    pub async fn keys(&self) -> Result<Vec<KeyRow>> {
        let rows = sqlx::query(
            "SELECT key_id, name, role, robot_id, secret_sha256, created_at, expires_at, revoked_at \
             FROM api_keys ORDER BY created_at, key_id",
        )
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                let c = Columns::new(r, "api_keys", "key_id")?;
                let hash: Vec<u8> = c.get("secret_sha256")?;
                let secret_sha256 = <[u8; 32]>::try_from(hash.as_slice())
                    .map_err(|_| c.corrupt("hash is not 32 bytes"))?;
                Ok(KeyRow {
                    name: c.get("name")?,
                    role: c.get("role")?,
                    robot_id: c.get("robot_id")?,
                    secret_sha256,
                    created_at_ms: c.get("created_at")?,
                    expires_at_ms: c.get("expires_at")?,
                    revoked_at_ms: c.get("revoked_at")?,
                    key_id: c.id,
                })
            })
            .collect()
    }

    /// Mark a key revoked; false when there is no such key (revoking twice keeps
    /// the first time).
    pub async fn revoke_key(&self, key_id: &str, at_ms: i64) -> Result<bool> {
        let done = sqlx::query(
            "UPDATE api_keys SET revoked_at = coalesce(revoked_at, $1) WHERE key_id = $2",
        )
        .bind(at_ms)
        .bind(key_id)
        .execute(&self.pool)
        .await?;
        Ok(done.rows_affected() > 0)
    }
}
