//! minisign-compatible keys and signatures. Keys are made and read with the
//! `minisign` crate; signing uses deterministic Ed25519 (RFC 8032) so that
//! two builds of the same sources with the same key are byte-identical
//! (minisign itself adds random noise to each signature).

use base64::Engine;
use blake2::{Blake2b512, Digest};
use ed25519_dalek::{Signer, SigningKey};

#[derive(Debug, thiserror::Error)]
pub enum SignError {
    #[error("{0}")]
    Key(String),
}

pub struct SecretKey {
    keynum: [u8; 8],
    signing: SigningKey,
}

impl SecretKey {
    /// Reads a minisign secret key file; `password` for an encrypted one.
    pub fn from_text(text: &str, password: Option<String>) -> Result<SecretKey, SignError> {
        let raw = match password {
            Some(p) => {
                let bx = minisign::SecretKeyBox::from_string(text)
                    .map_err(|e| SignError::Key(format!("not a minisign secret key: {e}")))?;
                bx.into_secret_key(Some(p))
                    .map_err(|e| SignError::Key(format!("cannot open the secret key: {e}")))?
                    .to_bytes()
            }
            // Unencrypted keys are read directly: the minisign tool's own
            // (`minisign -G -W`) leave the checksum empty, which the crate
            // refuses. The key pair check below still catches damage.
            None => {
                let line = text.lines().nth(1).ok_or_else(|| {
                    SignError::Key("not a minisign secret key: no key line".into())
                })?;
                let raw = base64::engine::general_purpose::STANDARD
                    .decode(line.trim())
                    .map_err(|e| SignError::Key(format!("not a minisign secret key: {e}")))?;
                if raw.len() != 158 || &raw[..2] != b"Ed" {
                    return Err(SignError::Key("not a minisign Ed25519 secret key".into()));
                }
                if raw[2..4] != [0, 0] {
                    return Err(SignError::Key(
                        "the secret key is encrypted: give its password with --password-env".into(),
                    ));
                }
                raw
            }
        };
        // sig_alg 2, kdf_alg 2, chk_alg 2, salt 32, opslimit 8, memlimit 8, then keynum 8 and the key 64.
        let (keynum, key) = (&raw[54..62], &raw[62..126]);
        let mut kp = [0u8; 64];
        kp.copy_from_slice(key);
        let signing = SigningKey::from_keypair_bytes(&kp)
            .map_err(|e| SignError::Key(format!("secret key is damaged: {e}")))?;
        Ok(SecretKey {
            keynum: keynum.try_into().expect("8 bytes"),
            signing,
        })
    }

    /// A minisign signature file (prehashed "ED" form) over `data`.
    pub fn sign(&self, data: &[u8], trusted_comment: &str) -> String {
        let b64 = base64::engine::general_purpose::STANDARD;
        let hash = Blake2b512::digest(data);
        let sig = self.signing.sign(&hash).to_bytes();
        let mut line = Vec::with_capacity(74);
        line.extend_from_slice(b"ED");
        line.extend_from_slice(&self.keynum);
        line.extend_from_slice(&sig);
        let mut global = sig.to_vec();
        global.extend_from_slice(trusted_comment.as_bytes());
        let global_sig = self.signing.sign(&global).to_bytes();
        format!(
            "untrusted comment: signature from lianpu-content\n{}\ntrusted comment: {trusted_comment}\n{}\n",
            b64.encode(line),
            b64.encode(global_sig)
        )
    }
}

/// A new unencrypted key pair as (public key file, secret key file) text.
pub fn keygen(password: Option<String>) -> Result<(String, String), SignError> {
    let kp = match password {
        Some(p) => minisign::KeyPair::generate_encrypted_keypair(Some(p)),
        None => minisign::KeyPair::generate_unencrypted_keypair(),
    }
    .map_err(|e| SignError::Key(e.to_string()))?;
    let pk = kp
        .pk
        .to_box()
        .map_err(|e| SignError::Key(e.to_string()))?
        .into_string();
    let sk = kp
        .sk
        .to_box(Some("lianpu-content secret key"))
        .map_err(|e| SignError::Key(e.to_string()))?
        .into_string();
    Ok((pk, sk))
}
