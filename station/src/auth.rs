//! Who may command the drone: bearer tokens, each with the operator's
//! name, compared in constant time, and a guard that refuses a request
//! whose nonce was seen before (a replayed request).
//!
//! Pure: the caller reads the token file or the environment and hands
//! over their text; nothing here touches a file, a clock or the network.
//! Only the tokens' hashes are kept, and no token is ever formatted into
//! an error or a log line.

use sha2::{Digest, Sha256};
use std::collections::{BTreeSet, VecDeque};

/// One operator's token. Only its hash is kept.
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

/// The operators who may command, each by name: what the command log
/// records as who sent a command.
#[derive(Clone)]
pub struct Tokens {
    named: Vec<(String, Token)>,
}

/// The name given to a token that comes without one (the environment's,
/// a generated one, a file line with the token alone).
pub const DEFAULT_OPERATOR: &str = "operator";

impl Tokens {
    /// One token, for [`DEFAULT_OPERATOR`].
    pub fn single(token: Token) -> Tokens {
        Tokens {
            named: vec![(DEFAULT_OPERATOR.to_string(), token)],
        }
    }

    /// Tokens from a token file's text: one a line, `NAME TOKEN` or the
    /// token alone; blank lines and lines starting with `#` are skipped.
    /// `source` names the file in errors; a line's token never appears
    /// in one.
    pub fn parse(text: &str, source: &str) -> Result<Tokens, String> {
        let mut named: Vec<(String, Token)> = Vec::new();
        for (k, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let at = format!("{source} line {}", k + 1);
            let mut words = line.split_whitespace();
            let (name, token) = match (words.next(), words.next(), words.next()) {
                (Some(t), None, _) => (DEFAULT_OPERATOR, t),
                (Some(n), Some(t), None) => (n, t),
                _ => return Err(format!("{at}: expected `NAME TOKEN` or a token alone")),
            };
            if name.len() > 40
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            {
                return Err(format!(
                    "{at}: an operator's name is at most 40 letters, digits, '-', '_' or '.'"
                ));
            }
            if named.iter().any(|(n, _)| n == name) {
                return Err(format!("{at}: the name {name} is given twice"));
            }
            let token = Token::new(token).map_err(|e| format!("{at}: {e}"))?;
            named.push((name.to_string(), token));
        }
        if named.is_empty() {
            return Err(format!("{source}: no token in it"));
        }
        Ok(Tokens { named })
    }

    /// The name of the operator whose token `offered` is, if any. Every
    /// token is compared, so the time taken does not say which matched.
    pub fn who(&self, offered: &str) -> Option<&str> {
        let mut found = None;
        for (name, t) in &self.named {
            if t.matches(offered) && found.is_none() {
                found = Some(name.as_str());
            }
        }
        found
    }

    /// How many operators.
    pub fn len(&self) -> usize {
        self.named.len()
    }

    /// Never true: a set is made with at least one token.
    pub fn is_empty(&self) -> bool {
        self.named.is_empty()
    }
}

/// Why a nonce was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NonceError {
    /// Not 8 to 64 letters, digits or `-` (a malformed request: 400).
    Malformed,
    /// Seen before: a replayed request (409).
    Replayed,
}

impl std::fmt::Display for NonceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            NonceError::Malformed => "the nonce must be 8 to 64 letters, digits or '-'",
            NonceError::Replayed => "this request was sent before (its nonce is used): refused",
        })
    }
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

    /// Whether a nonce looks like one (checked before anything is kept).
    pub fn well_formed(nonce: &str) -> bool {
        (8..=64).contains(&nonce.len())
            && nonce.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
    }

    /// Accepts a fresh nonce of 8 to 64 letters, digits or `-`, once.
    pub fn check(&mut self, nonce: &str) -> Result<(), NonceError> {
        if !Self::well_formed(nonce) {
            return Err(NonceError::Malformed);
        }
        if self.seen.contains(nonce) {
            return Err(NonceError::Replayed);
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
    fn a_token_file_names_its_operators_and_never_quotes_a_token() {
        let t = Tokens::parse(
            "# the farm's operators\nalice aaaaaaaaaaaaaaaa-1\n\nbob bbbbbbbbbbbbbbbb-2\n",
            "tokens.txt",
        )
        .expect("parses");
        assert_eq!(t.len(), 2);
        assert_eq!(t.who("aaaaaaaaaaaaaaaa-1"), Some("alice"));
        assert_eq!(t.who("bbbbbbbbbbbbbbbb-2"), Some("bob"));
        assert_eq!(t.who("cccccccccccccccc-3"), None);
        let alone = Tokens::parse("dddddddddddddddd-4\n", "f").expect("parses");
        assert_eq!(alone.who("dddddddddddddddd-4"), Some(DEFAULT_OPERATOR));
        for (text, says) in [
            (
                "alice short-secret",
                "tokens.txt line 1: a token needs at least 16",
            ),
            ("a b c", "tokens.txt line 1: expected"),
            (
                "al/ce aaaaaaaaaaaaaaaa-1",
                "tokens.txt line 1: an operator's name",
            ),
            (
                "x aaaaaaaaaaaaaaaa-1\nx bbbbbbbbbbbbbbbb-2",
                "tokens.txt line 2: the name x",
            ),
            ("# nothing\n", "tokens.txt: no token"),
        ] {
            let e = Tokens::parse(text, "tokens.txt").err().expect("refused");
            assert!(e.starts_with(says), "{e}");
            assert!(
                !e.contains("short-secret") && !e.contains("aaaaaaaa"),
                "{e}"
            );
        }
    }

    #[test]
    fn a_nonce_is_used_once_and_must_look_like_one() {
        let mut g = NonceGuard::new(2);
        assert!(g.check("aaaaaaaa-1").is_ok());
        assert_eq!(g.check("aaaaaaaa-1"), Err(NonceError::Replayed));
        assert_eq!(g.check("short"), Err(NonceError::Malformed));
        assert_eq!(g.check("has spaces in it"), Err(NonceError::Malformed));
        assert!(g.check("bbbbbbbb-2").is_ok());
        assert!(g.check("cccccccc-3").is_ok());
        // Forgotten after `keep` newer ones.
        assert!(g.check("aaaaaaaa-1").is_ok());
    }
}
