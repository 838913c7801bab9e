//! `dgui bench link --version 5,10`: the per-version summaries side by side, so a change
//! in one wire format's cost (v10's float state is 1377 bytes against v5's 2373) shows
//! beside the other's on the same machine and run.

use std::net::IpAddr;

/// The address for the `i`-th version's robot: `base` + i in the last octet.
pub fn nth_address(base: IpAddr, i: usize) -> anyhow::Result<IpAddr> {
    match base {
        IpAddr::V4(v4) => {
            let mut o = v4.octets();
            let last = usize::from(o[3]) + i;
            o[3] = u8::try_from(last)
                .map_err(|_| anyhow::anyhow!("--listen {base}: no room for {} robots", i + 1))?;
            Ok(IpAddr::from(o))
        }
        IpAddr::V6(_) if i == 0 => Ok(base),
        IpAddr::V6(_) => anyhow::bail!("--listen {base}: several versions need an IPv4 address"),
    }
}

fn cell(v: &serde_json::Value, path: &[&str]) -> String {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    match x {
        serde_json::Value::Null => "-".into(),
        other => other.to_string(),
    }
}

pub fn print_side_by_side(runs: &[(u16, serde_json::Value)]) {
    let rows: [(&str, &[&str]); 11] = [
        ("rtt median µs", &["rtt_us", "median"]),
        ("rtt p99 µs", &["rtt_us", "p99"]),
        ("rtt p99.9 µs", &["rtt_us", "p999"]),
        ("rtt max µs", &["rtt_us", "max"]),
        ("client median µs", &["client_us", "median"]),
        ("client p99 µs", &["client_us", "p99"]),
        ("cycles", &["cycles"]),
        ("lost cycles", &["lost_cycles"]),
        ("missed commands", &["missed_commands"]),
        ("sim overruns", &["sim_overruns"]),
        ("reflexes", &["reflexes"]),
    ];
    print!("{:<18}", "FCI version");
    for (v, _) in runs {
        print!("{:>12}", format!("v{v}"));
    }
    println!();
    for (name, path) in rows {
        print!("{name:<18}");
        for (_, s) in runs {
            print!("{:>12}", cell(s, path));
        }
        println!();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_get_consecutive_addresses() {
        let base: IpAddr = "127.0.7.10".parse().unwrap();
        assert_eq!(
            nth_address(base, 1).unwrap(),
            "127.0.7.11".parse::<IpAddr>().unwrap()
        );
        assert!(nth_address("127.0.7.255".parse().unwrap(), 1).is_err());
    }
}
