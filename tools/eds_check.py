#!/usr/bin/env python3
"""Check EDS files against the rules of CiA 306 (EDS version 4.0), with nothing but the Python
standard library: an EDS consumer independent of hoistsim's generator and of python `canopen`.

usage: eds_check.py FILE.eds...

Checked: the mandatory sections and their keys; the object lists (mandatory objects 0x1000,
0x1001, 0x1018 present, SupportedObjects counts, every listed object has a section and every
object section is listed); per object its ObjectType, and for VAR DataType, AccessType and
PDOMapping, for ARRAY/RECORD SubNumber equal to its sub-sections with sub-index 0 an UNSIGNED8
holding the highest sub-index; data and access types known; default values inside the type's
range and inside LowLimit/HighLimit ($NODEID evaluated for node 1); NrOfRXPDO/NrOfTXPDO equal to
the PDO communication objects; every default PDO mapping naming existing, PDO-mappable objects
of the stated size, at most 64 bits. Prints one line per file ("ok: FILE, N objects") or every
violation found, and exits 1 if any.
"""
import configparser
import re
import sys

TYPES = {0x1: (1, 0, 1), 0x2: (8, -128, 127), 0x3: (16, -2**15, 2**15 - 1), 0x4: (32, -2**31, 2**31 - 1),
         0x5: (8, 0, 255), 0x6: (16, 0, 2**16 - 1), 0x7: (32, 0, 2**32 - 1), 0x8: (32, None, None),
         0x9: (None, None, None)}
ACCESS = {"ro", "wo", "rw", "rwr", "rww", "const"}
FILEINFO = ["FileName", "FileVersion", "FileRevision", "EDSVersion", "Description", "CreationTime",
            "CreationDate", "CreatedBy", "ModificationTime", "ModificationDate", "ModifiedBy"]
DEVICEINFO = ["VendorName", "VendorNumber", "ProductName", "ProductNumber", "RevisionNumber",
              "OrderCode", "SimpleBootUpMaster", "SimpleBootUpSlave", "Granularity",
              "DynamicChannelsSupported", "GroupMessaging", "NrOfRXPDO", "NrOfTXPDO", "LSS_Supported"]


def number(text, node=1):
    t = text.strip().replace("$NODEID", str(node))
    if re.fullmatch(r"[0-9+\-x a-fA-F]+", t) is None:
        raise ValueError(text)
    return eval(t, {"__builtins__": {}})  # digits, hex and + only (checked above)


def check(path):
    errs = []
    cp = configparser.ConfigParser(interpolation=None, strict=True)
    cp.optionxform = str
    with open(path, encoding="ascii") as f:
        cp.read_file(f)
    for sec, keys in (("FileInfo", FILEINFO), ("DeviceInfo", DEVICEINFO)):
        if not cp.has_section(sec):
            errs.append(f"missing [{sec}]")
            continue
        errs += [f"[{sec}] lacks {k}" for k in keys if not cp.has_option(sec, k)]
    if cp.has_section("FileInfo") and cp.get("FileInfo", "EDSVersion", fallback="") != "4.0":
        errs.append("EDSVersion is not 4.0")
    listed = []
    for sec in ("MandatoryObjects", "OptionalObjects", "ManufacturerObjects"):
        if not cp.has_section(sec):
            errs.append(f"missing [{sec}]")
            continue
        n = int(cp.get(sec, "SupportedObjects"))
        entries = [cp.get(sec, str(k)) for k in range(1, n + 1) if cp.has_option(sec, str(k))]
        if len(entries) != n or len(cp.options(sec)) != n + 1:
            errs.append(f"[{sec}] SupportedObjects={n} but {len(cp.options(sec)) - 1} entries")
        idx = [number(e) for e in entries]
        if sec == "MandatoryObjects":
            errs += [f"mandatory object 0x{m:04X} not listed" for m in (0x1000, 0x1001, 0x1018) if m not in idx]
        if sec == "ManufacturerObjects":
            errs += [f"0x{i:04X} is not a manufacturer object" for i in idx if not 0x2000 <= i <= 0x5FFF]
        listed += idx
    objects = {int(s, 16) for s in cp.sections() if re.fullmatch(r"[0-9A-Fa-f]{4}", s)}
    errs += [f"[{i:04X}] is not listed" for i in sorted(objects - set(listed))]
    errs += [f"0x{i:04X} listed without a section" for i in sorted(set(listed) - objects)]
    var = {}

    def entry(sec, where):
        e = []
        for k in ("ParameterName", "DataType", "AccessType", "PDOMapping"):
            if not cp.has_option(sec, k):
                e.append(f"{where} lacks {k}")
        if e:
            return e, None
        ty = number(cp.get(sec, "DataType"))
        acc = cp.get(sec, "AccessType").lower()
        pdo = cp.get(sec, "PDOMapping")
        if ty not in TYPES:
            e.append(f"{where}: unknown DataType 0x{ty:04X}")
            return e, None
        if acc not in ACCESS:
            e.append(f"{where}: unknown AccessType {acc}")
        if pdo not in ("0", "1"):
            e.append(f"{where}: PDOMapping {pdo}")
        bits, lo, hi = TYPES[ty]
        d = cp.get(sec, "DefaultValue", fallback=None)
        if d is not None and ty != 0x9 and ty != 0x8 and d.strip():
            try:
                v = number(d)
                if not lo <= v <= hi:
                    e.append(f"{where}: DefaultValue {d} outside the type's range")
                for k, ok in (("LowLimit", lambda l: v >= l), ("HighLimit", lambda h: v <= h)):
                    if cp.has_option(sec, k) and not ok(number(cp.get(sec, k))):
                        e.append(f"{where}: DefaultValue {d} beyond {k} {cp.get(sec, k)}")
            except ValueError:
                e.append(f"{where}: DefaultValue {d!r} is not a number")
        return e, (ty, acc, pdo == "1", d)

    for i in sorted(objects):
        sec = f"{i:04X}"
        ot = number(cp.get(sec, "ObjectType", fallback="0x7"))
        if not cp.has_option(sec, "ParameterName"):
            errs.append(f"[{sec}] lacks ParameterName")
        if ot == 0x7:
            e, v = entry(sec, f"[{sec}]")
            errs += e
            var[(i, 0)] = v
        elif ot in (0x8, 0x9):
            subs = [s for s in cp.sections() if re.fullmatch(sec + r"sub[0-9A-Fa-f]+", s, re.IGNORECASE)]
            n = number(cp.get(sec, "SubNumber", fallback="-1"))
            if n != len(subs):
                errs.append(f"[{sec}] SubNumber={n} but {len(subs)} sub-sections")
            highest = 0
            for s in subs:
                k = int(s[len(sec) + 3:], 16)
                highest = max(highest, k)
                e, v = entry(s, f"[{s}]")
                errs += e
                var[(i, k)] = v
            s0 = var.get((i, 0))
            if s0 is None:
                errs.append(f"[{sec}] has no sub-index 0")
            elif s0[0] != 0x5 or number(s0[3] or "-1") != highest and i not in range(0x1600, 0x1800) and i not in range(0x1A00, 0x1C00):
                errs.append(f"[{sec}sub0] must be UNSIGNED8 with the highest sub-index {highest}")
        else:
            errs.append(f"[{sec}] ObjectType 0x{ot:X} unknown")
    rx = sum(1 for i in objects if 0x1400 <= i <= 0x15FF)
    tx = sum(1 for i in objects if 0x1800 <= i <= 0x19FF)
    if cp.has_section("DeviceInfo"):
        if int(cp.get("DeviceInfo", "NrOfRXPDO", fallback="-1")) != rx:
            errs.append(f"NrOfRXPDO is not the {rx} RPDO communication objects")
        if int(cp.get("DeviceInfo", "NrOfTXPDO", fallback="-1")) != tx:
            errs.append(f"NrOfTXPDO is not the {tx} TPDO communication objects")
    for base in (0x1600, 0x1A00):
        for i in [i for i in objects if base <= i < base + 0x200]:
            n = number(var.get((i, 0), (0, 0, 0, "0"))[3] or "0")
            bits = 0
            for k in range(1, n + 1):
                m = number(var[(i, k)][3])
                target = var.get((m >> 16, (m >> 8) & 0xFF))
                size = m & 0xFF
                if target is None:
                    errs.append(f"0x{i:04X}:{k} maps 0x{m:08X}, an object that does not exist")
                    continue
                if not target[2]:
                    errs.append(f"0x{i:04X}:{k} maps 0x{m:08X}, which is not PDO-mappable")
                if TYPES[target[0]][0] != size:
                    errs.append(f"0x{i:04X}:{k} maps {size} bits of a {TYPES[target[0]][0]}-bit object")
                bits += size
            if bits > 64:
                errs.append(f"0x{i:04X} maps {bits} bits (more than 64)")
    return errs, len(objects)


def main():
    bad = 0
    for path in sys.argv[1:]:
        try:
            errs, n = check(path)
        except (configparser.Error, ValueError, KeyError, OSError) as e:
            errs, n = [f"unreadable: {e}"], 0
        if errs:
            bad += 1
            for e in errs:
                print(f"{path}: {e}")
        else:
            print(f"ok: {path}, {n} objects")
    return 1 if bad or len(sys.argv) < 2 else 0


if __name__ == "__main__":
    sys.exit(main())
