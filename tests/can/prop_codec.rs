//! Property tests: every DBC signal round-trips over its whole range (within half an LSB), the
//! strict encoder refuses everything outside it, and decoding any 8 bytes never fails.

use hoistsim::can::dbc::{self, SIGNALS};
use proptest::prelude::*;

fn round_trip(message: &str, signal: &str, v: f64) -> Option<f64> {
    macro_rules! rt {
        ($t:ty) => {{
            let mut m = <$t>::default();
            if !m.set(signal, v) {
                return None; // not representable in the field: refused
            }
            let b = m.encode().ok()?;
            <$t>::decode(&b).ok()?.get(signal)
        }};
    }
    match message {
        "PlantCabin1" => rt!(dbc::PlantCabin1),
        "PlantCabin2" => rt!(dbc::PlantCabin2),
        "PlantTensions" => rt!(dbc::PlantTensions),
        "PlantElongation" => rt!(dbc::PlantElongation),
        "PlantDrum" => rt!(dbc::PlantDrum),
        "PlantStatus" => rt!(dbc::PlantStatus),
        "PlantSupervision" => rt!(dbc::PlantSupervision),
        "PlantRope1" => rt!(dbc::PlantRope1),
        "PlantRope2" => rt!(dbc::PlantRope2),
        "PlantRope3" => rt!(dbc::PlantRope3),
        "PlantRope4" => rt!(dbc::PlantRope4),
        "PlantRope5" => rt!(dbc::PlantRope5),
        "PlantRope6" => rt!(dbc::PlantRope6),
        "PlantRope7" => rt!(dbc::PlantRope7),
        "PlantRope8" => rt!(dbc::PlantRope8),
        "PlantRopeCreepA" => rt!(dbc::PlantRopeCreepA),
        "PlantRopeCreepB" => rt!(dbc::PlantRopeCreepB),
        "DriveCommand" => rt!(dbc::DriveCommand),
        // A message this table lacks would pass the refusal test vacuously: fail instead.
        m => panic!("message {m} not covered by the test: add it"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_signal_round_trips_over_its_range(idx in 0..SIGNALS.len(), frac in 0.0f64..=1.0) {
        let s = &SIGNALS[idx];
        let mut v = s.min + (s.max - s.min) * frac;
        if s.factor == 1.0 && s.offset == 0.0 {
            v = v.round();
        }
        let back = round_trip(s.message, s.signal, v).expect("in-range values encode");
        prop_assert!((back - v).abs() <= 0.5 * s.factor * (1.0 + 1e-9), "{}.{}: {} -> {}", s.message, s.signal, v, back);
    }

    #[test]
    fn strict_encoding_refuses_out_of_range(idx in 0..SIGNALS.len(), over in 1.0f64..1e6) {
        let s = &SIGNALS[idx];
        if s.size == 1 {
            return Ok(()); // booleans have no outside
        }
        prop_assert!(round_trip(s.message, s.signal, s.max + over * s.factor).is_none());
        prop_assert!(round_trip(s.message, s.signal, s.min - over * s.factor).is_none());
    }

    #[test]
    fn decoding_any_payload_of_any_id_never_panics(id in 0u32..0x800, ext in any::<bool>(), data in proptest::collection::vec(any::<u8>(), 0..=64)) {
        let _ = dbc::Message::decode(id, ext, &data);
    }
}
