//! Which requests the station answers at all, and what every answer
//! carries: the `Host` must be an address, `localhost`, or a name the
//! operator allowed (so a DNS-rebinding page cannot read the farm), a
//! browser's `Origin` must be the station's own for the live feed and
//! commands (so another site's page cannot watch or press buttons), and
//! every answer carries a content security policy, `nosniff` and
//! `frame-ancestors 'none'`.
//!
//! Pure: it reads a request's headers and writes a response's; it never
//! looks at a token or a body.

use axum::http::{HeaderMap, HeaderValue, header};

/// The policy every answer is sent with: the page loads only the
/// station's own scripts, styles, images and connections, and no page
/// may frame it.
pub const CONTENT_SECURITY_POLICY: &str = "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// The names the station answers to beyond addresses and `localhost`.
#[derive(Debug, Clone, Default)]
pub struct HostPolicy {
    allowed: Vec<String>,
}

impl HostPolicy {
    /// Addresses, `localhost` and these names (compared without case).
    pub fn new(allowed: &[String]) -> HostPolicy {
        HostPolicy {
            allowed: allowed.iter().map(|h| h.to_ascii_lowercase()).collect(),
        }
    }

    /// Whether a `Host` header's name (port aside) is one to answer.
    pub fn allows_host(&self, host: &str) -> bool {
        let name = host_name(host).to_ascii_lowercase();
        name == "localhost"
            || name.parse::<std::net::IpAddr>().is_ok()
            || self.allowed.contains(&name)
    }

    /// Checks a request's headers: `Err` with the status and why when
    /// it is not to be answered. `strict_origin` is for the live feed
    /// and commands, where a browser's `Origin` must be the station's.
    pub fn check(&self, headers: &HeaderMap, strict_origin: bool) -> Result<(), (u16, String)> {
        let host = match headers.get(header::HOST).map(|h| h.to_str()) {
            Some(Ok(h)) => h,
            Some(Err(_)) => return Err((400, "the Host header is not text".into())),
            None => return Err((400, "no Host header".into())),
        };
        if !self.allows_host(host) {
            return Err((
                403,
                format!(
                    "this station does not answer to the name {:?}; start it with --allow-host NAME to add it",
                    host_name(host)
                ),
            ));
        }
        if !strict_origin {
            return Ok(());
        }
        match headers.get(header::ORIGIN).map(|o| o.to_str()) {
            None => Ok(()),
            Some(Ok(origin)) if same_origin(origin, host) => Ok(()),
            Some(Ok(origin)) => Err((
                403,
                format!(
                    "a page from {origin:?} may not use this station (it is not the station's own page)"
                ),
            )),
            Some(Err(_)) => Err((400, "the Origin header is not text".into())),
        }
    }
}

/// A `Host` value's name: `[::1]:80` -> `::1`, `farm:8780` -> `farm`.
fn host_name(host: &str) -> &str {
    let host = host.trim();
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or(rest);
    }
    match host.rsplit_once(':') {
        Some((name, port)) if !name.contains(':') && port.chars().all(|c| c.is_ascii_digit()) => {
            name
        }
        _ => host,
    }
}

/// Whether a browser's `Origin` is `http://HOST` or `https://HOST`.
fn same_origin(origin: &str, host: &str) -> bool {
    let rest = origin
        .strip_prefix("https://")
        .or_else(|| origin.strip_prefix("http://"));
    rest.is_some_and(|r| r.eq_ignore_ascii_case(host.trim()))
}

/// Adds the security headers to an answer.
pub fn secure_headers(h: &mut HeaderMap) {
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CONTENT_SECURITY_POLICY),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&'static str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, HeaderValue::from_str(v).expect("header"));
        }
        h
    }

    #[test]
    fn addresses_localhost_and_allowed_names_are_answered_and_no_other() {
        let p = HostPolicy::new(&["Guard.Farm.lan".to_string()]);
        for ok in [
            "127.0.0.1:8780",
            "192.168.1.20",
            "[::1]:8780",
            "localhost:8780",
            "guard.farm.lan:8443",
        ] {
            assert!(p.allows_host(ok), "{ok}");
        }
        for bad in [
            "evil.example:8780",
            "rebind.attacker.test",
            "guard.farm.lan.evil",
        ] {
            assert!(!p.allows_host(bad), "{bad}");
        }
        let e = p
            .check(&headers(&[("host", "evil.example:8780")]), false)
            .expect_err("refused");
        assert_eq!(e.0, 403);
        assert!(
            e.1.contains("\"evil.example\"") && e.1.contains("--allow-host"),
            "{}",
            e.1
        );
        assert_eq!(p.check(&HeaderMap::new(), false).map_err(|e| e.0), Err(400));
    }

    #[test]
    fn a_browser_origin_must_be_the_stations_own_for_live_and_commands() {
        let p = HostPolicy::default();
        let own = headers(&[
            ("host", "127.0.0.1:8780"),
            ("origin", "http://127.0.0.1:8780"),
        ]);
        assert!(p.check(&own, true).is_ok());
        let tls = headers(&[
            ("host", "10.0.0.5:8443"),
            ("origin", "https://10.0.0.5:8443"),
        ]);
        assert!(p.check(&tls, true).is_ok());
        let other = headers(&[
            ("host", "127.0.0.1:8780"),
            ("origin", "http://evil.example"),
        ]);
        assert_eq!(p.check(&other, true).map_err(|e| e.0), Err(403));
        assert!(p.check(&other, false).is_ok(), "a plain GET of the page");
        let port = headers(&[
            ("host", "127.0.0.1:8780"),
            ("origin", "http://127.0.0.1:9999"),
        ]);
        assert_eq!(p.check(&port, true).map_err(|e| e.0), Err(403));
        let none = headers(&[("host", "127.0.0.1:8780")]);
        assert!(p.check(&none, true).is_ok(), "curl and scripts send none");
    }

    #[test]
    fn every_answer_gets_the_security_headers() {
        let mut h = HeaderMap::new();
        secure_headers(&mut h);
        assert_eq!(h["x-content-type-options"], "nosniff");
        assert!(
            h["content-security-policy"]
                .to_str()
                .is_ok_and(|v| v.contains("frame-ancestors 'none'"))
        );
    }
}
