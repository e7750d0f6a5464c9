//! Opening SocketCAN: a kernel without CAN gives a clear error with the way out.

#[cfg(all(target_os = "linux", feature = "socketcan"))]
#[test]
fn missing_can_support_or_interface_is_a_clear_error() {
    match hoistsim::can::socketcan_bus::open("hoistsim-none0") {
        Ok(_) => panic!("an interface of that name cannot exist"),
        Err(e) => {
            let m = e.to_string();
            assert!(m.contains("hoistsim-none0"), "{m}");
            // Either the kernel has no AF_CAN (this CI) or the interface is missing.
            assert!(
                m.contains("socketcand") || m.contains("vcan-setup"),
                "the message must say what to do: {m}"
            );
        }
    }
}
