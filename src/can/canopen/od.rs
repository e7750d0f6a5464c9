//! One node's object dictionary: the table the SDO server reads and writes, the PDOs map
//! and the EDS is written from (one table, three uses). Values are kept as raw little-endian
//! bits (every numeric type here fits 32 bits); strings are constants. Built once at start-up;
//! reading and writing never allocate.

/// A CiA 301 data type (the number is the type's index in the dictionary, as the EDS spells it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DataType {
    /// BOOLEAN.
    Boolean = 0x0001,
    /// INTEGER8.
    I8 = 0x0002,
    /// INTEGER16.
    I16 = 0x0003,
    /// INTEGER32.
    I32 = 0x0004,
    /// UNSIGNED8.
    U8 = 0x0005,
    /// UNSIGNED16.
    U16 = 0x0006,
    /// UNSIGNED32.
    U32 = 0x0007,
    /// REAL32.
    Real32 = 0x0008,
    /// VISIBLE_STRING (constants only).
    VisibleString = 0x0009,
}

impl DataType {
    /// Size on the wire, bytes (strings: 0, their length is the text's).
    pub(crate) fn bytes(self) -> usize {
        match self {
            DataType::Boolean | DataType::I8 | DataType::U8 => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::Real32 => 4,
            DataType::VisibleString => 0,
        }
    }
    /// Signed integer type.
    pub(crate) fn signed(self) -> bool {
        matches!(self, DataType::I8 | DataType::I16 | DataType::I32)
    }
    /// The raw bits as a number (sign-extended for signed types); REAL32 gives its bits.
    pub(crate) fn to_i64(self, raw: u32) -> i64 {
        match self {
            DataType::I8 => raw as u8 as i8 as i64,
            DataType::I16 => raw as u16 as i16 as i64,
            DataType::I32 => raw as i32 as i64,
            _ => raw as i64,
        }
    }
}

/// Access type, as CiA 306 spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Access {
    /// Read only (the device changes it).
    Ro,
    /// Read and write.
    Rw,
    /// Constant.
    Const,
}

impl Access {
    /// The EDS keyword.
    pub(crate) fn eds(self) -> &'static str {
        match self {
            Access::Ro => "ro",
            Access::Rw => "rw",
            Access::Const => "const",
        }
    }
}

/// The object kind of an index (CiA 306 ObjectType).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ObjectKind {
    /// A single value at sub-index 0 (0x7).
    Var,
    /// Sub-entries of one type (0x8).
    Array,
    /// Sub-entries of mixed types (0x9).
    Record,
}

/// One sub-index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Entry {
    /// Index.
    pub(crate) index: u16,
    /// Sub-index.
    pub(crate) sub: u8,
    /// Parameter name (EDS `ParameterName`).
    pub(crate) name: &'static str,
    /// Type.
    pub(crate) ty: DataType,
    /// Access.
    pub(crate) access: Access,
    /// May be mapped into a PDO.
    pub(crate) pdo: bool,
    /// Default value (raw bits).
    pub(crate) default: u32,
    /// Smallest value a write may set (as a number of the type), if any.
    pub(crate) low: Option<i64>,
    /// Largest value a write may set, if any.
    pub(crate) high: Option<i64>,
    /// Text of a string constant.
    pub(crate) text: &'static str,
    /// Current value (raw bits).
    pub(crate) value: u32,
}

/// One index: its name, kind and sub-entries (a range of the entry list).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Object {
    /// Index.
    pub(crate) index: u16,
    /// Name.
    pub(crate) name: &'static str,
    /// Kind.
    pub(crate) kind: ObjectKind,
    /// First entry.
    pub(crate) first: usize,
    /// Number of entries.
    pub(crate) count: usize,
}

/// Why an SDO request was refused: the CiA 301 abort codes this server gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Abort {
    /// Toggle bit not alternated.
    Toggle = 0x0503_0000,
    /// Client/server command specifier not valid or unknown.
    Command = 0x0504_0001,
    /// Attempt to write a read-only object.
    ReadOnly = 0x0601_0002,
    /// Object does not exist in the object dictionary.
    NoObject = 0x0602_0000,
    /// Object cannot be mapped to the PDO.
    NotMappable = 0x0604_0041,
    /// The number and length of the objects to be mapped would exceed the PDO length.
    PdoLength = 0x0604_0042,
    /// Data type does not match, length of service parameter does not match.
    Length = 0x0607_0010,
    /// Sub-index does not exist.
    NoSub = 0x0609_0011,
    /// Invalid value for parameter (download only).
    InvalidValue = 0x0609_0030,
    /// Value of parameter written too high.
    TooHigh = 0x0609_0031,
    /// Value of parameter written too low.
    TooLow = 0x0609_0032,
    /// Data cannot be transferred because of the present device state.
    DeviceState = 0x0800_0022,
}

/// A node's dictionary.
#[derive(Debug, Clone)]
pub(crate) struct Dictionary {
    /// Objects by ascending index.
    pub(crate) objects: Vec<Object>,
    /// Entries, grouped by object, ascending sub-index.
    pub(crate) entries: Vec<Entry>,
}

/// A sub-entry being declared (see [`Dictionary::record`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sub {
    /// Sub-index.
    pub(crate) sub: u8,
    /// Name.
    pub(crate) name: &'static str,
    /// Type.
    pub(crate) ty: DataType,
    /// Access.
    pub(crate) access: Access,
    /// PDO-mappable.
    pub(crate) pdo: bool,
    /// Default (raw bits).
    pub(crate) default: u32,
    /// Accepted range of a write.
    pub(crate) range: Option<(i64, i64)>,
}

/// A sub-entry with no range.
pub(crate) const fn sub(
    sub: u8,
    name: &'static str,
    ty: DataType,
    access: Access,
    pdo: bool,
    default: u32,
) -> Sub {
    Sub {
        sub,
        name,
        ty,
        access,
        pdo,
        default,
        range: None,
    }
}

impl Sub {
    /// The same with an accepted range.
    pub(crate) const fn range(self, lo: i64, hi: i64) -> Sub {
        Sub {
            range: Some((lo, hi)),
            ..self
        }
    }
}

impl Dictionary {
    /// An empty dictionary.
    pub(crate) fn new() -> Self {
        Self {
            objects: Vec::new(),
            entries: Vec::new(),
        }
    }

    fn push_object(&mut self, index: u16, name: &'static str, kind: ObjectKind, subs: &[Sub]) {
        let first = self.entries.len();
        for s in subs {
            self.entries.push(Entry {
                index,
                sub: s.sub,
                name: s.name,
                ty: s.ty,
                access: s.access,
                pdo: s.pdo,
                default: s.default,
                low: s.range.map(|r| r.0),
                high: s.range.map(|r| r.1),
                text: "",
                value: s.default,
            });
        }
        self.objects.push(Object {
            index,
            name,
            kind,
            first,
            count: subs.len(),
        });
    }

    /// A VAR object.
    pub(crate) fn var(&mut self, index: u16, s: Sub) {
        self.push_object(index, s.name, ObjectKind::Var, &[Sub { sub: 0, ..s }]);
    }

    /// A VISIBLE_STRING constant.
    pub(crate) fn text(&mut self, index: u16, name: &'static str, text: &'static str) {
        self.var(
            index,
            sub(0, name, DataType::VisibleString, Access::Const, false, 0),
        );
        if let Some(e) = self.entries.last_mut() {
            e.text = text;
        }
    }

    /// A RECORD (or ARRAY) object; sub-index 0 ("highest sub-index supported") is added
    /// unless `subs` declares it (a PDO mapping's sub 0 is the writable entry count).
    pub(crate) fn record(
        &mut self,
        index: u16,
        name: &'static str,
        kind: ObjectKind,
        subs: &[Sub],
    ) {
        let mut all: Vec<Sub> = Vec::with_capacity(subs.len() + 1);
        if subs.first().is_none_or(|s| s.sub != 0) {
            let highest = subs.iter().map(|s| s.sub).max().unwrap_or(0);
            all.push(sub(
                0,
                "Highest sub-index supported",
                DataType::U8,
                Access::Const,
                false,
                highest as u32,
            ));
        }
        all.extend_from_slice(subs);
        self.push_object(index, name, kind, &all);
    }

    /// Sort the objects by index (declared in any order; entries stay grouped).
    pub(crate) fn finish(mut self) -> Self {
        self.objects.sort_by_key(|o| o.index);
        self
    }

    /// The object at `index`.
    pub(crate) fn object(&self, index: u16) -> Option<&Object> {
        self.objects
            .binary_search_by_key(&index, |o| o.index)
            .ok()
            .map(|i| &self.objects[i])
    }

    /// The position of an entry in [`Self::entries`], or the abort a request for it gets.
    pub(crate) fn find(&self, index: u16, sub: u8) -> Result<usize, Abort> {
        let o = self.object(index).ok_or(Abort::NoObject)?;
        self.entries[o.first..o.first + o.count]
            .iter()
            .position(|e| e.sub == sub)
            .map(|p| o.first + p)
            .ok_or(Abort::NoSub)
    }

    /// The current value of an entry that exists (0 otherwise).
    pub(crate) fn get(&self, index: u16, sub: u8) -> u32 {
        self.find(index, sub).map_or(0, |i| self.entries[i].value)
    }

    /// Set a value from the device side (no access check).
    pub(crate) fn set(&mut self, at: usize, raw: u32) {
        self.entries[at].value = raw;
    }

    /// What an SDO write of `data` to `(index, sub)` would store, checked for existence,
    /// access, length and range; the caller applies the device's own rules and then stores.
    pub(crate) fn check_write(
        &self,
        index: u16,
        sub: u8,
        data: &[u8],
    ) -> Result<(usize, u32), Abort> {
        let at = self.find(index, sub)?;
        let e = &self.entries[at];
        if e.access != Access::Rw {
            return Err(Abort::ReadOnly);
        }
        if data.len() != e.ty.bytes() {
            return Err(Abort::Length);
        }
        let mut b = [0u8; 4];
        b[..data.len()].copy_from_slice(data);
        let raw = u32::from_le_bytes(b);
        if e.ty == DataType::Boolean && raw > 1 {
            return Err(Abort::InvalidValue);
        }
        let v = e.ty.to_i64(raw);
        if let Some(hi) = e.high {
            if v > hi {
                return Err(Abort::TooHigh);
            }
        }
        if let Some(lo) = e.low {
            if v < lo {
                return Err(Abort::TooLow);
            }
        }
        Ok((at, raw))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dict() -> Dictionary {
        let mut d = Dictionary::new();
        d.var(
            0x1000,
            sub(
                0,
                "Device type",
                DataType::U32,
                Access::Const,
                false,
                0x0402,
            ),
        );
        d.var(
            0x6071,
            sub(0, "Target torque", DataType::I16, Access::Rw, true, 0).range(-3000, 3000),
        );
        d.record(
            0x1018,
            "Identity",
            ObjectKind::Record,
            &[sub(1, "Vendor-ID", DataType::U32, Access::Ro, false, 7)],
        );
        d.finish()
    }

    #[test]
    fn every_refusal_has_its_abort_code() {
        let d = dict();
        assert_eq!(d.check_write(0x2000, 0, &[0; 2]), Err(Abort::NoObject));
        assert_eq!(d.check_write(0x1018, 9, &[0; 4]), Err(Abort::NoSub));
        assert_eq!(d.check_write(0x1000, 0, &[0; 4]), Err(Abort::ReadOnly));
        assert_eq!(d.check_write(0x1018, 1, &[0; 4]), Err(Abort::ReadOnly));
        assert_eq!(d.check_write(0x6071, 0, &[0; 4]), Err(Abort::Length));
        assert_eq!(
            d.check_write(0x6071, 0, &3001i16.to_le_bytes()),
            Err(Abort::TooHigh)
        );
        assert_eq!(
            d.check_write(0x6071, 0, &(-3001i16).to_le_bytes()),
            Err(Abort::TooLow)
        );
        assert_eq!(
            d.check_write(0x6071, 0, &(-3000i16).to_le_bytes()),
            Ok((1, 0xF448))
        );
        assert_eq!(d.get(0x1018, 0), 1, "highest sub-index of a record");
    }
}
