//! Group name → gid, for the control socket's owner group.

use std::ffi::CString;

pub fn gid_of(name: &str) -> Option<libc::gid_t> {
    let cname = CString::new(name).ok()?;
    let mut len = 16 * 1024;
    // Groups with many members need a bigger buffer (ERANGE); give up at 1 MiB.
    while len <= 1 << 20 {
        let mut buf = vec![0 as libc::c_char; len];
        // SAFETY: zeroed `group` is a valid out-parameter for getgrnam_r.
        let mut grp: libc::group = unsafe { std::mem::zeroed() };
        let mut result: *mut libc::group = std::ptr::null_mut();
        // SAFETY: every pointer is valid for the call and buf's length is passed.
        let rc = unsafe {
            libc::getgrnam_r(
                cname.as_ptr(),
                &mut grp,
                buf.as_mut_ptr(),
                buf.len(),
                &mut result,
            )
        };
        if rc == libc::ERANGE {
            len *= 4;
            continue;
        }
        if rc != 0 || result.is_null() {
            return None;
        }
        return Some(grp.gr_gid);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_exists_and_nonsense_does_not() {
        assert_eq!(gid_of("root"), Some(0));
        assert_eq!(gid_of("no-such-group-dgui-test"), None);
        assert_eq!(gid_of("bad\0name"), None);
    }
}
