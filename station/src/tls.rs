//! The station's TLS identity: a certificate and key from the operator's
//! files, or a self-signed pair made on first start and kept, so that the
//! fingerprint an operator pinned stays right from night to night; and
//! the two fingerprints printed for pinning (the certificate's SHA-256,
//! as browsers show it, and its public key's, as Chromium's
//! `--ignore-certificate-errors-spki-list` and HPKP take it).
//!
//! It reads and writes only the files it is pointed at (a kept key is
//! written readable by its owner only) and never prints a key.

use base64::Engine as _;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where the certificate comes from.
#[derive(Debug, Clone)]
pub enum TlsSource {
    /// The operator's own certificate chain and key (PEM files).
    Files {
        /// The certificate chain, leaf first.
        cert: PathBuf,
        /// Its private key.
        key: PathBuf,
    },
    /// A self-signed certificate kept in `dir` (`station-cert.pem`,
    /// `station-key.pem`), made there on first start for `names`.
    SelfSigned {
        /// The folder it is kept in.
        dir: PathBuf,
        /// The names and addresses it is made for.
        names: Vec<String>,
    },
}

/// A loaded identity, ready to serve.
#[derive(Clone)]
pub struct TlsIdentity {
    /// The server configuration (HTTP/1.1 only).
    pub config: Arc<rustls::ServerConfig>,
    /// The leaf certificate's SHA-256, as `AB:CD:...`.
    pub cert_sha256: String,
    /// Its public key's SHA-256 in base64, for pinning.
    pub spki_sha256_base64: String,
    /// Where it came from, for the log: a path, and whether it was just made.
    pub describe: String,
}

/// Why TLS could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A file could not be read or written.
    #[error("{path}: {why}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// The certificate and key do not make a usable identity.
    #[error("the TLS certificate and key: {0}")]
    Identity(String),
}

fn file_err(path: &Path, why: impl std::fmt::Display) -> TlsError {
    TlsError::File {
        path: path.to_path_buf(),
        why: why.to_string(),
    }
}

/// Loads (or, for a self-signed one not yet made, makes and keeps) the
/// identity.
pub fn load(source: &TlsSource) -> Result<TlsIdentity, TlsError> {
    let (cert_path, key_path, made) = match source {
        TlsSource::Files { cert, key } => (cert.clone(), key.clone(), false),
        TlsSource::SelfSigned { dir, names } => {
            let cert = dir.join("station-cert.pem");
            let key = dir.join("station-key.pem");
            let made = if cert.exists() && key.exists() {
                false
            } else {
                make_self_signed(dir, &cert, &key, names)?;
                true
            };
            (cert, key, made)
        }
    };
    let chain: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(&cert_path)
        .map_err(|e| file_err(&cert_path, e))?
        .collect::<Result<_, _>>()
        .map_err(|e| file_err(&cert_path, format!("not a PEM certificate: {e}")))?;
    let Some(leaf) = chain.first() else {
        return Err(file_err(&cert_path, "no certificate in it"));
    };
    let key = PrivateKeyDer::from_pem_file(&key_path)
        .map_err(|e| file_err(&key_path, format!("no PEM private key in it: {e}")))?;
    let spki = spki_of(leaf).map_err(|e| file_err(&cert_path, e))?;
    let cert_sha256 = colon_hex(&Sha256::digest(leaf.as_ref()));
    let spki_sha256_base64 = base64::engine::general_purpose::STANDARD.encode(Sha256::digest(spki));
    // ring, not aws-lc-rs: no CMake-built C library in the cold build.
    // rustls marks ring's provider deprecated only because it has no
    // post-quantum key exchange yet.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let mut config = rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|e| TlsError::Identity(e.to_string()))?
        .with_no_client_auth()
        .with_single_cert(chain, key)
        .map_err(|e| TlsError::Identity(e.to_string()))?;
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    let describe = if made {
        format!("self-signed, made now and kept in {}", cert_path.display())
    } else {
        format!("{}", cert_path.display())
    };
    Ok(TlsIdentity {
        config: Arc::new(config),
        cert_sha256,
        spki_sha256_base64,
        describe,
    })
}

fn make_self_signed(dir: &Path, cert: &Path, key: &Path, names: &[String]) -> Result<(), TlsError> {
    use std::io::Write;
    use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|e| file_err(dir, format!("cannot make the folder: {e}")))?;
    let made = rcgen::generate_simple_self_signed(names.to_vec())
        .map_err(|e| TlsError::Identity(format!("cannot make a self-signed certificate: {e}")))?;
    let mut k = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(key)
        .map_err(|e| file_err(key, e))?;
    k.write_all(pem("PRIVATE KEY", &made.signing_key.serialize_der()).as_bytes())
        .map_err(|e| file_err(key, e))?;
    std::fs::write(cert, pem("CERTIFICATE", made.cert.der())).map_err(|e| file_err(cert, e))?;
    Ok(())
}

/// DER as PEM text (RFC 7468: base64 in lines of 64).
fn pem(label: &str, der: &[u8]) -> String {
    let b64 = base64::engine::general_purpose::STANDARD.encode(der);
    let mut out = format!("-----BEGIN {label}-----\n");
    for line in b64.as_bytes().chunks(64) {
        out.push_str(&String::from_utf8_lossy(line));
        out.push('\n');
    }
    out.push_str(&format!("-----END {label}-----\n"));
    out
}

/// `AB:CD:...` of some bytes.
pub fn colon_hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(":")
}

/// One DER element at the start of `b`: its tag, and the element whole
/// and its content.
fn der_element(b: &[u8]) -> Result<(u8, &[u8], &[u8]), String> {
    let short = || "the certificate ends inside an element".to_string();
    let tag = *b.first().ok_or_else(short)?;
    let first = *b.get(1).ok_or_else(short)?;
    let (len, head) = if first < 0x80 {
        (usize::from(first), 2)
    } else {
        let n = usize::from(first & 0x7f);
        if n == 0 || n > 4 {
            return Err(format!(
                "a DER length of {n} bytes is not one a certificate uses"
            ));
        }
        let bytes = b.get(2..2 + n).ok_or_else(short)?;
        (
            bytes.iter().fold(0usize, |a, x| (a << 8) | usize::from(*x)),
            2 + n,
        )
    };
    let end = head.checked_add(len).ok_or_else(short)?;
    let whole = b.get(..end).ok_or_else(short)?;
    Ok((tag, whole, &whole[head..]))
}

/// The DER SubjectPublicKeyInfo inside an X.509 certificate (what a
/// public-key pin is the hash of).
pub fn spki_of(cert_der: &[u8]) -> Result<&[u8], String> {
    const SEQUENCE: u8 = 0x30;
    let (tag, _, cert) = der_element(cert_der)?;
    if tag != SEQUENCE {
        return Err("not an X.509 certificate (it does not start with a SEQUENCE)".into());
    }
    let (tag, _, tbs) = der_element(cert)?;
    if tag != SEQUENCE {
        return Err("not an X.509 certificate (no to-be-signed SEQUENCE)".into());
    }
    let mut rest = tbs;
    // version [0] (optional), serial, signature, issuer, validity,
    // subject, then the key.
    let (tag, whole, _) = der_element(rest)?;
    if tag == 0xa0 {
        rest = &rest[whole.len()..];
    }
    for _ in 0..5 {
        let (_, whole, _) = der_element(rest)?;
        rest = &rest[whole.len()..];
    }
    let (tag, spki, _) = der_element(rest)?;
    if tag != SEQUENCE {
        return Err("the certificate's public key is not where X.509 puts it".into());
    }
    Ok(spki)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcgen::PublicKeyData;

    #[test]
    fn the_public_key_found_in_a_certificate_is_the_one_it_was_made_with() {
        let made = rcgen::generate_simple_self_signed(vec!["localhost".into(), "10.0.0.5".into()])
            .expect("certificate");
        let spki = spki_of(made.cert.der()).expect("found");
        assert_eq!(spki, made.signing_key.subject_public_key_info().as_slice());
        assert!(spki_of(&made.cert.der()[..40]).is_err());
        assert!(spki_of(b"\x02\x01\x00").is_err());
        assert!(spki_of(b"").is_err());
    }

    #[test]
    fn a_self_signed_identity_is_made_once_and_kept() {
        let dir = std::env::temp_dir().join(format!("guard-tls-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let src = TlsSource::SelfSigned {
            dir: dir.clone(),
            names: vec!["localhost".into()],
        };
        let first = load(&src).expect("made");
        assert!(first.describe.contains("made now"), "{}", first.describe);
        let again = load(&src).expect("kept");
        assert_eq!(first.cert_sha256, again.cert_sha256);
        assert_eq!(first.spki_sha256_base64, again.spki_sha256_base64);
        assert_eq!(first.cert_sha256.len(), 32 * 3 - 1);
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(dir.join("station-key.pem"))
            .expect("key")
            .permissions()
            .mode();
        assert_eq!(mode & 0o077, 0, "the key is its owner's alone");
        std::fs::write(dir.join("station-key.pem"), "not a key").expect("spoil");
        let e = load(&src).err().expect("refused");
        assert!(e.to_string().contains("station-key.pem"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
