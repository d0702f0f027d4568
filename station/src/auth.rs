//! Who may command the drone: a bearer token compared in constant time,
//! and a guard that refuses a request whose nonce was seen before (a
//! replayed request). Pure: the caller supplies the token's bytes.

use sha2::{Digest, Sha256};
use std::collections::{BTreeSet, VecDeque};

/// The operator's token. Only its hash is kept.
#[derive(Clone)]
pub struct Token {
    hash: [u8; 32],
}

impl Token {
    /// A token from its text (at least 16 characters).
    pub fn new(text: &str) -> Result<Token, String> {
        let t = text.trim();
        if t.len() < 16 {
            return Err(format!(
                "a token needs at least 16 characters (this one has {})",
                t.len()
            ));
        }
        Ok(Token { hash: hash(t) })
    }

    /// A fresh token from 16 random bytes (`/dev/urandom`), as hex, with
    /// the token itself: print it once, it is not kept.
    pub fn generate() -> std::io::Result<(Token, String)> {
        use std::io::Read;
        let mut b = [0u8; 16];
        std::fs::File::open("/dev/urandom")?.read_exact(&mut b)?;
        let text: String = b.iter().map(|x| format!("{x:02x}")).collect();
        Ok((Token { hash: hash(&text) }, text))
    }

    /// Whether `offered` is the token (constant time in its content).
    pub fn matches(&self, offered: &str) -> bool {
        let h = hash(offered.trim());
        h.iter()
            .zip(self.hash.iter())
            .fold(0u8, |a, (x, y)| a | (x ^ y))
            == 0
    }
}

fn hash(s: &str) -> [u8; 32] {
    Sha256::digest(s.as_bytes()).into()
}

/// Remembers the latest nonces; a nonce seen before is a replay.
pub struct NonceGuard {
    seen: BTreeSet<String>,
    order: VecDeque<String>,
    keep: usize,
}

impl NonceGuard {
    /// A guard that remembers the last `keep` nonces.
    pub fn new(keep: usize) -> NonceGuard {
        NonceGuard {
            seen: BTreeSet::new(),
            order: VecDeque::new(),
            keep: keep.max(1),
        }
    }

    /// Accepts a fresh nonce of 8 to 64 letters, digits or `-`, once.
    pub fn check(&mut self, nonce: &str) -> Result<(), String> {
        let ok_chars = nonce.chars().all(|c| c.is_ascii_alphanumeric() || c == '-');
        if !(8..=64).contains(&nonce.len()) || !ok_chars {
            return Err("the nonce must be 8 to 64 letters, digits or '-'".into());
        }
        if self.seen.contains(nonce) {
            return Err("this request was sent before (its nonce is used): refused".into());
        }
        self.seen.insert(nonce.to_string());
        self.order.push_back(nonce.to_string());
        while self.order.len() > self.keep {
            if let Some(old) = self.order.pop_front() {
                self.seen.remove(&old);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_matches_itself_only() {
        let t = Token::new("correct horse battery staple").expect("token");
        assert!(t.matches("correct horse battery staple"));
        assert!(!t.matches("correct horse battery stapler"));
        assert!(!t.matches(""));
        assert!(Token::new("short").is_err());
        let (g, text) = Token::generate().expect("urandom");
        assert_eq!(text.len(), 32);
        assert!(g.matches(&text));
        assert!(!g.matches("correct horse battery staple"));
    }

    #[test]
    fn a_nonce_is_used_once_and_must_look_like_one() {
        let mut g = NonceGuard::new(2);
        assert!(g.check("aaaaaaaa-1").is_ok());
        assert!(g.check("aaaaaaaa-1").is_err());
        assert!(g.check("short").is_err());
        assert!(g.check("has spaces in it").is_err());
        assert!(g.check("bbbbbbbb-2").is_ok());
        assert!(g.check("cccccccc-3").is_ok());
        // Forgotten after `keep` newer ones.
        assert!(g.check("aaaaaaaa-1").is_ok());
    }
}
