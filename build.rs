//! Generates the typed CAN codec from `can-dbc/hoist.dbc` at build time (one struct per
//! message, one typed field per signal). Removing or renaming a signal in the DBC is therefore
//! a compile error wherever code uses it. Scaling is done in f64 with round-half-even, exactly
//! as cantools encodes, so the golden vectors match bit for bit.

use can_dbc::{
    AttributeValue, AttributeValuedForObjectType, ByteOrder, Comment, Dbc, MessageId,
    ValueDescription, ValueType,
};
use std::fmt::Write;

fn snake(name: &str) -> String {
    let mut s = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, c) in chars.iter().enumerate() {
        if c.is_uppercase() {
            let prev_lower =
                i > 0 && (chars[i - 1].is_lowercase() || chars[i - 1].is_ascii_digit());
            if prev_lower {
                s.push('_');
            }
            s.extend(c.to_lowercase());
        } else {
            s.push(*c);
        }
    }
    s
}

fn unit_suffix(unit: &str) -> String {
    let u = unit
        .to_lowercase()
        .replace('/', "_")
        .replace(['^', '.'], "");
    if u.is_empty() {
        u
    } else {
        format!("_{u}")
    }
}

fn lit(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Bool,
    Int,
    Float,
}

/// FNV-1a, 64 bit (the same function as `hoistsim::provenance::fnv64`).
fn fnv64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The DBC's hash and the git commit the binary is built from, for `--version` and every
/// recording and summary.
fn provenance(dbc_text: &str) {
    println!(
        "cargo:rustc-env=HOISTSIM_DBC_FNV64={:016x}",
        fnv64(dbc_text.as_bytes())
    );
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(c) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{c}-dirty")
            } else {
                c
            }
        }
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=HOISTSIM_GIT_COMMIT={commit}");
    println!(
        "cargo:rustc-env=HOISTSIM_VERSION_TEXT={} (commit {commit}, DBC fnv64 {:016x})",
        std::env::var("CARGO_PKG_VERSION").unwrap_or_default(),
        fnv64(dbc_text.as_bytes())
    );
    // Never `.git/index`: every `git status` and IDE refresh rewrites it, and watching it
    // rebuilt the library and every test binary. The commit comes from HEAD and its ref; the
    // dirty mark is looked at again whenever what the binary is built from changes (the
    // sources, the configs and the DBC are watched below, Cargo.toml and this file by cargo).
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            let loose = std::path::Path::new(&dir).join(&r);
            if loose.exists() {
                println!("cargo:rerun-if-changed={}", loose.display());
            } else {
                println!("cargo:rerun-if-changed={dir}/packed-refs");
            }
        }
    }
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=Cargo.lock");
}

/// The shipped configs and scenarios, embedded so `demo`, `paper` and `scenario` run from any
/// directory (`config::read_text` falls back to them for a `config/...` path that does not
/// exist).
fn embed_configs() {
    let root =
        std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let mut files = Vec::new();
    for dir in ["config", "config/scenarios"] {
        println!("cargo:rerun-if-changed={dir}");
        let mut v: Vec<_> = std::fs::read_dir(root.join(dir))
            .map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        v.retain(|p: &std::path::PathBuf| p.extension().is_some_and(|x| x == "toml"));
        v.sort();
        for p in v {
            let name = format!(
                "{dir}/{}",
                p.file_name().unwrap_or_default().to_string_lossy()
            );
            println!("cargo:rerun-if-changed={name}");
            files.push((name, p));
        }
    }
    let mut out = String::from("/// Shipped configs and scenarios by repository path.\npub(crate) const EMBEDDED: &[(&str, &str)] = &[\n");
    for (name, p) in files {
        out += &format!(
            "    ({name:?}, include_str!({:?})),\n",
            p.display().to_string()
        );
    }
    out += "];\n";
    let dest = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it"))
        .join("embedded_configs.rs");
    std::fs::write(dest, out).expect("write embedded_configs.rs");
}

fn main() {
    embed_configs();
    let path = "can-dbc/hoist.dbc";
    println!("cargo:rerun-if-changed={path}");
    println!("cargo:rerun-if-changed=build.rs");
    let text = std::fs::read_to_string(path).expect("read can-dbc/hoist.dbc");
    provenance(&text);
    let dbc =
        Dbc::try_from(text.as_str()).unwrap_or_else(|e| panic!("{path} does not parse: {e:?}"));
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it"))
        .join("hoist_dbc.rs");
    std::fs::write(out, generate(&dbc)).expect("write hoist_dbc.rs");
}

// ---- the codec generator: the DBC in, Rust source out (a committed snapshot of the output,
// can-dbc/hoist.dbc.rs.snapshot, is compared by a unit test of can::dbc) ----

/// One signal as the generated struct holds it.
struct Field {
    sig: can_dbc::Signal,
    /// The struct field's name (snake case, unit suffix for scaled signals).
    name: String,
    /// Its Rust type.
    ty: String,
    kind: Kind,
    signed: bool,
}

/// A message's place in the `Message` enum and the tables: (name, id, extended).
type Variant = (String, u32, bool);

fn msg_comment(dbc: &Dbc, id: MessageId) -> Option<String> {
    dbc.comments().iter().find_map(|c| match c {
        Comment::Message { id: i, comment } if *i == id => Some(comment.clone()),
        _ => None,
    })
}

fn sig_comment(dbc: &Dbc, id: MessageId, name: &str) -> Option<String> {
    dbc.comments().iter().find_map(|c| match c {
        Comment::Signal {
            message_id,
            name: n,
            comment,
        } if *message_id == id && n == name => Some(comment.clone()),
        _ => None,
    })
}

fn cycle_ms(dbc: &Dbc, id: MessageId) -> Option<f64> {
    dbc.attribute_values().iter().find_map(|a| match a.value() {
        AttributeValuedForObjectType::MessageDefinition(i, Some(v))
            if *i == id && a.name() == "GenMsgCycleTime" =>
        {
            match v {
                AttributeValue::U64(x) => Some(*x as f64),
                AttributeValue::I64(x) => Some(*x as f64),
                AttributeValue::Double(x) => Some(*x),
                AttributeValue::String(_) => None,
            }
        }
        _ => None,
    })
}

fn choices(dbc: &Dbc, id: MessageId, name: &str) -> Option<Vec<(i64, String)>> {
    dbc.value_descriptions().iter().find_map(|v| match v {
        ValueDescription::Signal {
            message_id,
            name: n,
            value_descriptions,
        } if *message_id == id && n == name => Some(
            value_descriptions
                .iter()
                .map(|d| (*d.id() as i64, d.description().clone()))
                .collect::<Vec<_>>(),
        ),
        _ => None,
    })
}

/// The whole generated module.
fn generate(dbc: &Dbc) -> String {
    let mut o = String::new();
    let w = &mut o;
    writeln!(
        w,
        "// @generated by build.rs from can-dbc/hoist.dbc. Do not edit."
    )
    .unwrap();
    let mut variants: Vec<Variant> = Vec::new();
    let mut sig_table = Vec::new();
    for m in dbc.messages() {
        variants.push(message(w, dbc, m, &mut sig_table));
    }
    message_enum(w, &variants);
    tables(w, &variants, &sig_table);
    o
}

/// One message: its struct, constants, encoders, decoder and access by name. Adds its rows
/// to the signal table.
fn message(
    w: &mut String,
    dbc: &Dbc,
    m: &can_dbc::Message,
    sig_table: &mut Vec<String>,
) -> Variant {
    let (id, extended) = match *m.id() {
        MessageId::Standard(i) => (u32::from(i), false),
        MessageId::Extended(i) => (i, true),
    };
    let name = m.name();
    let dlc = *m.size();
    assert!(dlc <= 8, "{name}: only classic CAN frames are supported");
    let doc = msg_comment(dbc, *m.id())
        .unwrap_or_else(|| panic!("message {name} has no comment (CM_ BO_)"));
    let cyc = cycle_ms(dbc, *m.id()).unwrap_or(0.0) as u32;
    let tx = match m.transmitter() {
        can_dbc::Transmitter::NodeName(n) => n.clone(),
        can_dbc::Transmitter::VectorXXX => "Vector__XXX".into(),
    };
    writeln!(
        w,
        "\n/// {doc}\n///\n/// Id 0x{id:03X}, DLC {dlc}, sent by {tx} every {cyc} ms."
    )
    .unwrap();
    writeln!(
        w,
        "#[derive(Debug, Clone, Copy, PartialEq, Default)]\npub struct {name} {{"
    )
    .unwrap();
    let mut fields = Vec::new();
    for s in m.signals() {
        let f = field(name, s);
        let sdoc = sig_comment(dbc, *m.id(), s.name())
            .unwrap_or_else(|| panic!("signal {name}.{} has no comment (CM_ SG_)", s.name()));
        let unit = if s.unit().is_empty() {
            String::new()
        } else {
            format!(" Unit: {}.", s.unit())
        };
        writeln!(
            w,
            "    /// {sdoc}{unit} Range {} to {}, resolution {}.",
            s.min, s.max, s.factor
        )
        .unwrap();
        writeln!(w, "    pub {}: {},", f.name, f.ty).unwrap();
        let table: String = choices(dbc, *m.id(), s.name())
            .unwrap_or_default()
            .iter()
            .map(|(v, d)| format!("({v}, {d:?}), "))
            .collect();
        sig_table.push(format!(
            "    SignalInfo {{ message: \"{name}\", signal: \"{}\", id: 0x{id:03X}, start_bit: {}, size: {}, signed: {}, factor: {}, offset: {}, min: {}, max: {}, unit: \"{}\", choices: &[{}] }},",
            s.name(), s.start_bit, s.size, f.signed, lit(s.factor), lit(s.offset), lit(s.min), lit(s.max), s.unit(), table.trim_end_matches(", ")
        ));
        fields.push(f);
    }
    writeln!(w, "}}\n\nimpl {name} {{").unwrap();
    constants(w, dbc, m, &fields, (id, extended, dlc, cyc));
    for saturating in [false, true] {
        encoder(w, &fields, saturating);
    }
    decoder(w, &fields);
    by_name(w, &fields);
    (name.clone(), id, extended)
}

/// A signal's field: its name, Rust type and kind.
fn field(message: &str, s: &can_dbc::Signal) -> Field {
    assert!(
        *s.byte_order() == ByteOrder::LittleEndian,
        "{message}.{}: only Intel byte order is supported",
        s.name()
    );
    let signed = *s.value_type() == ValueType::Signed;
    let kind = if s.size == 1 && s.factor == 1.0 && s.offset == 0.0 {
        Kind::Bool
    } else if s.factor == 1.0 && s.offset == 0.0 {
        Kind::Int
    } else {
        Kind::Float
    };
    let ty = match kind {
        Kind::Bool => "bool".to_string(),
        Kind::Float => "f64".to_string(),
        Kind::Int => {
            let bits = [8, 16, 32, 64].into_iter().find(|b| *b >= s.size).unwrap();
            format!("{}{}", if signed { "i" } else { "u" }, bits)
        }
    };
    let name = format!(
        "{}{}",
        snake(s.name()),
        if kind == Kind::Float {
            unit_suffix(s.unit())
        } else {
            String::new()
        }
    );
    Field {
        sig: s.clone(),
        name,
        ty,
        kind,
        signed,
    }
}

/// The message's constants: id, id type, DLC, cycle time, name, and a constant per value
/// description of an integer signal.
fn constants(
    w: &mut String,
    dbc: &Dbc,
    m: &can_dbc::Message,
    fields: &[Field],
    (id, extended, dlc, cyc): (u32, bool, u64, u32),
) {
    writeln!(
        w,
        "    /// CAN identifier.\n    pub const ID: u32 = 0x{id:03X};"
    )
    .unwrap();
    writeln!(
        w,
        "    /// Extended (29-bit) identifier.\n    pub const EXTENDED: bool = {extended};"
    )
    .unwrap();
    writeln!(
        w,
        "    /// Data length, bytes.\n    pub const DLC: usize = {dlc};"
    )
    .unwrap();
    writeln!(
        w,
        "    /// Cycle time from the DBC, ms.\n    pub const CYCLE_TIME_MS: u32 = {cyc};"
    )
    .unwrap();
    writeln!(
        w,
        "    /// Message name.\n    pub const NAME: &'static str = \"{}\";",
        m.name()
    )
    .unwrap();
    for f in fields {
        if let (Some(ch), Kind::Int) = (choices(dbc, *m.id(), f.sig.name()), f.kind) {
            for (v, d) in ch {
                let cname = format!(
                    "{}_{}",
                    snake(f.sig.name()).to_uppercase(),
                    snake(&d).to_uppercase()
                );
                writeln!(
                    w,
                    "    /// `{}` = {v}: {d}.\n    pub const {cname}: {} = {v};",
                    f.sig.name(),
                    f.ty
                )
                .unwrap();
            }
        }
    }
}

/// `encode` (refuses NaN and values outside the DBC range) or `encode_saturating` (sends
/// the nearest limit and counts it).
fn encoder(w: &mut String, fields: &[Field], saturating: bool) {
    if saturating {
        writeln!(w, "    /// Encode; a value outside its DBC range (or NaN) is sent at the nearest limit (0 for NaN) and\n    /// counted in `saturated`, never silently.\n    pub fn encode_saturating(&self, saturated: &mut u32) -> [u8; 8] {{\n        let mut bits: u64 = 0;").unwrap();
    } else {
        writeln!(w, "    /// Encode; refuses NaN and values outside the DBC range.\n    pub fn encode(&self) -> Result<[u8; 8], EncodeError> {{\n        let mut bits: u64 = 0;").unwrap();
    }
    for f in fields {
        let s = &f.sig;
        let (rmin, rmax): (i128, i128) = if f.signed {
            (-(1i128 << (s.size - 1)), (1i128 << (s.size - 1)) - 1)
        } else {
            (0, (1i128 << s.size) - 1)
        };
        let sname = s.name();
        let field = &f.name;
        match f.kind {
            Kind::Bool => writeln!(w, "        let raw: i64 = self.{field} as i64;").unwrap(),
            Kind::Int | Kind::Float => {
                let v = if f.kind == Kind::Int {
                    format!("self.{field} as f64")
                } else {
                    format!("self.{field}")
                };
                if saturating {
                    writeln!(w, "        let raw: i64 = {{ let v = {v}; let c = if v.is_nan() {{ 0.0 }} else {{ v.clamp({}, {}) }}; if c != v {{ *saturated += 1; }} let r = ((c - {}) / {}).round_ties_even(); r.clamp({rmin}.0, {rmax}.0) as i64 }};",
                        lit(s.min), lit(s.max), lit(s.offset), lit(s.factor)).unwrap();
                } else {
                    writeln!(w, "        let raw: i64 = {{ let v = {v}; if !v.is_finite() || v < {min} || v > {max} {{ return Err(EncodeError {{ message: Self::NAME, signal: \"{sname}\", value: v, min: {min}, max: {max} }}); }} let r = ((v - {}) / {}).round_ties_even(); if r < {rmin}.0 || r > {rmax}.0 {{ return Err(EncodeError {{ message: Self::NAME, signal: \"{sname}\", value: v, min: {min}, max: {max} }}); }} r as i64 }};",
                        lit(s.offset), lit(s.factor), min = lit(s.min), max = lit(s.max)).unwrap();
                }
            }
        }
        writeln!(
            w,
            "        bits |= ((raw as u64) & 0x{:X}) << {};",
            mask(s.size),
            s.start_bit
        )
        .unwrap();
    }
    let ret = if saturating { "out" } else { "Ok(out)" };
    writeln!(w, "        let mut out = [0u8; 8];\n        out[..Self::DLC].copy_from_slice(&bits.to_le_bytes()[..Self::DLC]);\n        {ret}\n    }}").unwrap();
}

fn mask(size: u64) -> u64 {
    if size == 64 {
        u64::MAX
    } else {
        (1u64 << size) - 1
    }
}

/// `decode` of a payload of exactly the DLC.
fn decoder(w: &mut String, fields: &[Field]) {
    writeln!(w, "    /// Decode a payload of exactly [`Self::DLC`] bytes.\n    pub fn decode(data: &[u8]) -> Result<Self, DecodeError> {{").unwrap();
    writeln!(w, "        if data.len() != Self::DLC {{ return Err(DecodeError::Length {{ message: Self::NAME, expected: Self::DLC, got: data.len() }}); }}").unwrap();
    writeln!(w, "        let mut b = [0u8; 8];\n        b[..Self::DLC].copy_from_slice(data);\n        let bits = u64::from_le_bytes(b);").unwrap();
    writeln!(w, "        Ok(Self {{").unwrap();
    for f in fields {
        let s = &f.sig;
        let raw = format!("((bits >> {}) & 0x{:X})", s.start_bit, mask(s.size));
        let raw = if f.signed {
            format!("((({raw} << {sh}) as i64) >> {sh})", sh = 64 - s.size)
        } else {
            format!("({raw} as i64)")
        };
        let val = match f.kind {
            Kind::Bool => format!("{raw} != 0"),
            Kind::Int => format!("{raw} as {}", f.ty),
            Kind::Float => format!("{raw} as f64 * {} + {}", lit(s.factor), lit(s.offset)),
        };
        writeln!(w, "            {}: {val},", f.name).unwrap();
    }
    writeln!(w, "        }})\n    }}").unwrap();
}

/// `get` and `set` by DBC signal name (tools and tests; never in the loop), and the end of
/// the message's `impl`.
fn by_name(w: &mut String, fields: &[Field]) {
    writeln!(w, "    /// Physical value of a signal by its DBC name (tools and tests only).\n    pub fn get(&self, signal: &str) -> Option<f64> {{\n        match signal {{").unwrap();
    for f in fields {
        let e = if f.kind == Kind::Bool {
            format!("self.{} as u8 as f64", f.name)
        } else {
            format!("self.{} as f64", f.name)
        };
        writeln!(w, "            \"{}\" => Some({e}),", f.sig.name()).unwrap();
    }
    writeln!(w, "            _ => None,\n        }}\n    }}").unwrap();
    writeln!(w, "    /// Set a signal by its DBC name (tools and tests only). False for an unknown name or a\n    /// value the field cannot hold exactly (never a silent cast).\n    pub fn set(&mut self, signal: &str, v: f64) -> bool {{\n        match signal {{").unwrap();
    for f in fields {
        let ty = &f.ty;
        let e = match f.kind {
            Kind::Bool => "{ if v != 0.0 && v != 1.0 { return false; } v != 0.0 }".to_string(),
            Kind::Int => format!("{{ if v.fract() != 0.0 || v < {ty}::MIN as f64 || v > {ty}::MAX as f64 {{ return false; }} v as {ty} }}"),
            Kind::Float => "v".to_string(),
        };
        writeln!(
            w,
            "            \"{}\" => self.{} = {e},",
            f.sig.name(),
            f.name
        )
        .unwrap();
    }
    writeln!(
        w,
        "            _ => return false,\n        }}\n        true\n    }}\n}}"
    )
    .unwrap();
}

/// The `Message` enum: decode by id, name, signal by name.
fn message_enum(w: &mut String, variants: &[Variant]) {
    writeln!(w, "\n/// Any message of the DBC.\n#[derive(Debug, Clone, Copy, PartialEq)]\npub enum Message {{").unwrap();
    for (n, _, _) in variants {
        writeln!(w, "    /// [`{n}`].\n    {n}({n}),").unwrap();
    }
    writeln!(w, "}}\n\nimpl Message {{\n    /// Decode by identifier.\n    pub fn decode(id: u32, extended: bool, data: &[u8]) -> Result<Self, DecodeError> {{\n        match (id, extended) {{").unwrap();
    for (n, id, ext) in variants {
        writeln!(
            w,
            "            (0x{id:03X}, {ext}) => {n}::decode(data).map(Message::{n}),"
        )
        .unwrap();
    }
    writeln!(
        w,
        "            _ => Err(DecodeError::UnknownId {{ id, extended }}),\n        }}\n    }}"
    )
    .unwrap();
    writeln!(w, "\n    /// The message's DBC name.\n    pub fn name(&self) -> &'static str {{\n        match self {{").unwrap();
    for (n, _, _) in variants {
        writeln!(w, "            Message::{n}(_) => {n}::NAME,").unwrap();
    }
    writeln!(w, "        }}\n    }}\n\n    /// A signal's physical value by its DBC name (None: not a signal of this message).\n    pub fn get(&self, signal: &str) -> Option<f64> {{\n        match self {{").unwrap();
    for (n, _, _) in variants {
        writeln!(w, "            Message::{n}(m) => m.get(signal),").unwrap();
    }
    writeln!(w, "        }}\n    }}\n}}").unwrap();
}

/// `SIGNALS` and `MESSAGES`, for tools and tests.
fn tables(w: &mut String, variants: &[Variant], sig_table: &[String]) {
    writeln!(w, "\n/// Every signal of the DBC (for tools and tests).\npub const SIGNALS: &[SignalInfo] = &[").unwrap();
    for s in sig_table {
        writeln!(w, "{s}").unwrap();
    }
    writeln!(w, "];").unwrap();
    writeln!(w, "\n/// Every message: (name, id, extended, dlc).\npub const MESSAGES: &[(&str, u32, bool)] = &[").unwrap();
    for (n, id, ext) in variants {
        writeln!(w, "    (\"{n}\", 0x{id:03X}, {ext}),").unwrap();
    }
    writeln!(w, "];").unwrap();
}
