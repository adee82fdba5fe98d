//! The ROS master, asked directly: its URI's `host:port`, and `getPid` as a small XML-RPC call of our own whose
//! every step is bounded by a timeout (rosrust's client has none, so a stopped master would hang the flight). The
//! start-up check and the in-flight watchdog of [`super::RosLink`] use it.

use ctrlgraph_core::Code;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

/// `host:port` of a master URI `http://HOST:PORT` (a trailing `/` or path is ignored, as ROS does).
pub(super) fn master_addr(uri: &str) -> Result<String, String> {
    let shape = "must look like http://HOST:PORT (e.g. http://127.0.0.1:11311)";
    let rest = uri
        .strip_prefix("http://")
        .ok_or_else(|| format!("master URI `{uri}` {shape}"))?;
    let hp = rest.split('/').next().unwrap_or("");
    let Some((host, port)) = hp.rsplit_once(':').filter(|(h, _)| !h.ends_with(':')) else {
        return Err(format!(
            "master URI `{uri}` has no port (the default is 11311: http://{hp}:11311)"
        ));
    };
    if host.is_empty() {
        return Err(format!("master URI `{uri}` has no host; it {shape}"));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(hp.to_string()),
        _ => Err(format!(
            "master URI `{uri}`: the port `{port}` is not a number from 1 to 65535"
        )),
    }
}

/// Why a call to the master failed.
#[derive(Debug, PartialEq)]
pub(super) enum MasterError {
    /// No TCP connection (nothing listens, or the host is not reachable).
    Unreachable(String),
    /// Connected, but no complete answer within the timeout (a stopped or hung master).
    NoAnswer(String),
    /// Answered, but not with a ROS master's `getPid` result.
    BadAnswer(String),
}

impl std::fmt::Display for MasterError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MasterError::Unreachable(e) => write!(f, "unreachable ({e})"),
            MasterError::NoAnswer(e) => write!(f, "did not answer ({e})"),
            MasterError::BadAnswer(e) => write!(f, "answered, but not as a ROS master ({e})"),
        }
    }
}

/// The master's `getPid`, as a hand-written XML-RPC POST over a plain TCP stream whose connect, write and read are
/// all bounded by `timeout` together (rosrust's client, hyper 0.10, has none). `Ok(pid)` when the master answers.
pub(super) fn master_pid(addr: &str, timeout: Duration) -> Result<i64, MasterError> {
    use std::io::{Read, Write};
    let deadline = Instant::now() + timeout;
    let left = || {
        deadline
            .checked_duration_since(Instant::now())
            .filter(|d| !d.is_zero())
    };
    let sa = addr
        .to_socket_addrs()
        .map_err(|e| MasterError::Unreachable(format!("cannot resolve {addr}: {e}")))?
        .next()
        .ok_or_else(|| MasterError::Unreachable(format!("cannot resolve {addr}")))?;
    let mut s = TcpStream::connect_timeout(&sa, timeout).map_err(|e| {
        if e.kind() == std::io::ErrorKind::TimedOut {
            MasterError::NoAnswer(format!(
                "no TCP connection within {} ms",
                timeout.as_millis()
            ))
        } else {
            MasterError::Unreachable(e.to_string())
        }
    })?;
    let late = || {
        MasterError::NoAnswer(format!(
            "no answer to getPid within {} ms",
            timeout.as_millis()
        ))
    };
    let body =
        "<?xml version=\"1.0\"?><methodCall><methodName>getPid</methodName><params><param><value>\
                <string>/ctrlgraph_watchdog</string></value></param></params></methodCall>";
    let req = format!(
        "POST /RPC2 HTTP/1.0\r\nHost: {addr}\r\nContent-Type: text/xml\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.set_write_timeout(Some(left().ok_or_else(late)?))
        .and_then(|_| s.write_all(req.as_bytes()))
        .map_err(|_| late())?;
    // HTTP/1.0: the server closes the connection after the answer; stop early once the document is complete.
    let mut got = Vec::with_capacity(512);
    let mut buf = [0u8; 512];
    loop {
        let d = left().ok_or_else(late)?;
        s.set_read_timeout(Some(d)).map_err(|_| late())?;
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                got.extend_from_slice(&buf[..n]);
                if got.windows(17).any(|w| w == b"</methodResponse>") || got.len() > 1 << 16 {
                    break;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return Err(late()),
        }
    }
    parse_pid(&String::from_utf8_lossy(&got))
}

/// The pid out of a master's answer to `getPid`: HTTP 200, then `[code, status, pid]` with code 1.
fn parse_pid(answer: &str) -> Result<i64, MasterError> {
    let bad = |why: &str| MasterError::BadAnswer(why.to_string());
    let status = answer.lines().next().unwrap_or("");
    if !status.starts_with("HTTP/") || status.split_whitespace().nth(1) != Some("200") {
        return Err(bad(&format!("HTTP status line `{}`", status.trim())));
    }
    if answer.contains("<fault>") {
        return Err(bad("an XML-RPC fault"));
    }
    if !answer.contains("</methodResponse>") {
        return Err(bad("an incomplete XML-RPC answer"));
    }
    // The integers of the answer in order: the status code and the pid (`<int>` or `<i4>`).
    let mut ints = vec![];
    let mut rest = answer;
    while let Some(i) = rest.find("<int>").or_else(|| rest.find("<i4>")) {
        let from = &rest[i..];
        let open = if from.starts_with("<int>") { 5 } else { 4 };
        let end = from[open..].find('<').map_or(from.len(), |e| e + open);
        ints.push(
            from[open..end]
                .trim()
                .parse::<i64>()
                .map_err(|_| bad("a malformed integer"))?,
        );
        rest = &from[end..];
    }
    match ints[..] {
        [1, pid] => Ok(pid),
        [code, _] => Err(bad(&format!("status code {code}"))),
        _ => Err(bad("no [code, status, pid] triple")),
    }
}

/// The message for a master that is not there or does not answer.
pub(super) fn master_error(uri: &str, e: &MasterError) -> String {
    let hint = match e {
        MasterError::Unreachable(_) => {
            "start it (`roscore`, or `rosmaster --core -p PORT`), or pass `--master http://HOST:PORT`"
        }
        MasterError::NoAnswer(_) => {
            "it accepts connections but does not answer: is it stopped (`kill -CONT PID`) or hung? restart it \
             (`roscore`, or `rosmaster --core -p PORT`), or pass `--master http://HOST:PORT`"
        }
        MasterError::BadAnswer(_) => "is this the ROS master's port? pass `--master http://HOST:PORT`",
    };
    format!(
        "error[{code}]: the ROS master at {uri} {e}\n  hint: {hint}",
        code = Code::RosMaster
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};
    use std::net::TcpListener;

    /// What rosmaster sends for `getPid`, byte for byte (Debian's python3-rosmaster, Python 3.11, asked by hand
    /// with the request `master_pid` sends): `[1, "", pid]`.
    const ANSWER: &str = "HTTP/1.1 200 OK\r\nServer: BaseHTTP/0.6 Python/3.11.2\r\nDate: Wed, 16 Dec 2026 10:51:34 GMT\r\n\
        Content-type: text/xml\r\nContent-length: 231\r\n\r\n<?xml version='1.0'?>\n<methodResponse>\n<params>\n\
        <param>\n<value><array><data>\n<value><int>1</int></value>\n<value><string></string></value>\n\
        <value><int>28919</int></value>\n</data></array></value>\n</param>\n</params>\n</methodResponse>\n";

    #[test]
    fn a_masters_get_pid_answer_gives_its_pid() {
        assert_eq!(parse_pid(ANSWER), Ok(28919));
        assert_eq!(
            parse_pid(&ANSWER.replace("<int>", "<i4>").replace("</int>", "</i4>")),
            Ok(28919)
        );
    }

    #[test]
    fn answers_that_are_not_a_masters_are_refused() {
        let bad = |s: &str| matches!(parse_pid(s), Err(MasterError::BadAnswer(_)));
        assert!(bad(&ANSWER.replace("200 OK", "404 Not Found")));
        assert!(bad(&ANSWER.replace("<int>1</int>", "<int>-1</int>")));
        assert!(bad(&ANSWER.replace("</methodResponse>", "")));
        assert!(bad("HTTP/1.0 200 OK\r\n\r\n<methodResponse><fault><value><struct></struct></value></fault></methodResponse>"));
        assert!(bad("SSH-2.0-OpenSSH_9.6\r\n"));
        assert!(bad(""));
    }

    /// A listener that reads the request and answers with `answer` (or holds the connection when `None`).
    fn server(answer: Option<&'static str>) -> (String, std::thread::JoinHandle<Vec<u8>>) {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap().to_string();
        let h = std::thread::spawn(move || {
            let (mut s, _) = l.accept().unwrap();
            s.set_read_timeout(Some(Duration::from_millis(300)))
                .unwrap();
            let mut req = vec![0u8; 4096];
            let n = s.read(&mut req).unwrap_or(0);
            req.truncate(n);
            match answer {
                Some(a) => s.write_all(a.as_bytes()).unwrap(),
                // Hold the connection open, unanswered, past the client's timeout.
                None => std::thread::sleep(Duration::from_millis(1500)),
            }
            req
        });
        (addr, h)
    }

    #[test]
    fn get_pid_over_tcp_sends_an_xml_rpc_call_and_reads_the_answer() {
        let (addr, h) = server(Some(ANSWER));
        assert_eq!(master_pid(&addr, Duration::from_secs(5)), Ok(28919));
        let req = String::from_utf8(h.join().unwrap()).unwrap();
        assert!(req.starts_with("POST /RPC2 HTTP/1.0\r\n"), "{req}");
        let (head, body) = req.split_once("\r\n\r\n").unwrap();
        assert!(
            head.contains(&format!("Content-Length: {}", body.len())),
            "{req}"
        );
        assert!(body.contains("<methodName>getPid</methodName>"), "{req}");
    }

    /// The point of issue 13: a server that accepts and never answers costs the timeout, not forever.
    #[test]
    fn a_master_that_never_answers_is_given_up_after_the_timeout() {
        let (addr, h) = server(None);
        let t0 = Instant::now();
        let r = master_pid(&addr, Duration::from_millis(300));
        let took = t0.elapsed();
        assert!(matches!(r, Err(MasterError::NoAnswer(_))), "{r:?}");
        // At least the timeout; at most the timeout plus scheduling slack on a loaded machine.
        assert!(
            took >= Duration::from_millis(300) && took < Duration::from_millis(1300),
            "{took:?}"
        );
        h.join().unwrap();
    }

    #[test]
    fn nothing_listening_is_unreachable() {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let r = master_pid(&format!("127.0.0.1:{port}"), Duration::from_millis(500));
        assert!(matches!(r, Err(MasterError::Unreachable(_))), "{r:?}");
        let e = master_error("http://127.0.0.1:1/", &r.unwrap_err());
        assert!(e.contains("unreachable") && e.contains("roscore"), "{e}");
    }

    #[test]
    fn master_addr_takes_host_and_port_of_an_http_uri() {
        assert_eq!(
            master_addr("http://127.0.0.1:11311").as_deref(),
            Ok("127.0.0.1:11311")
        );
        assert_eq!(
            master_addr("http://lab-pc:11312/").as_deref(),
            Ok("lab-pc:11312")
        );
        assert_eq!(
            master_addr("http://10.0.0.2:1/RPC2").as_deref(),
            Ok("10.0.0.2:1")
        );
        assert_eq!(
            master_addr("http://[::1]:11311/").as_deref(),
            Ok("[::1]:11311")
        );
    }

    #[test]
    fn master_addr_refuses_what_is_not_http_host_port_and_says_so() {
        let err = |u: &str| master_addr(u).unwrap_err();
        for u in [
            "https://lab-pc:11311",
            "lab-pc:11311",
            "",
            "HTTP://lab-pc:11311",
        ] {
            assert!(
                err(u).contains("must look like http://HOST:PORT"),
                "{u}: {}",
                err(u)
            );
        }
        assert!(
            err("http://lab-pc").contains("no port (the default is 11311: http://lab-pc:11311)")
        );
        assert!(err("http://lab-pc/").contains("no port"));
        assert!(err("http://[::1]").contains("no port"));
        assert!(err("http://:11311").contains("no host"));
        for (u, p) in [
            ("http://lab-pc:abc", "abc"),
            ("http://lab-pc:0", "0"),
            ("http://lab-pc:65536", "65536"),
            ("http://lab-pc:", ""),
        ] {
            assert!(
                err(u).contains(&format!("the port `{p}` is not a number from 1 to 65535")),
                "{u}: {}",
                err(u)
            );
        }
    }
}
