"""Writing .slog recordings from Python (../shared/specs/slog.md) and the SCIP 2.0
bytes a UTM-30LX sends (../shared/specs/scip2.md): what slant-import needs to make
a recording that every program of the project reads as it reads a flight."""
import struct
import zlib

MAGIC = b"SLANTLOG"
VERSION = 1
CH_SCANNER_RX, CH_SCANNER_TX, CH_NAV_RX, CH_OUT_TX, CH_EVENT = 1, 2, 3, 4, 5

STEPS = 1081  # AMIN 0 .. AMAX 1080
FRONT_STEP = 540
STEPS_PER_TURN = 1440
STEP_PERIOD_NS = 17361  # 25 ms / 1440, as the onboard chain places the rays
NO_OBJECT = 1  # range codes below DMIN: 1 = no object
DMIN_MM, DMAX_MM = 23, 30000
MD_REQUEST = "MD0000108001000"  # all steps, cluster 1, every scan, forever


class SlogWriter:
    """Appends whole records; the header carries the meta TOML text."""

    def __init__(self, path, meta_text):
        meta = meta_text.encode("utf-8")
        head = MAGIC + struct.pack("<HHI", VERSION, 0, len(meta)) + meta
        self._f = open(path, "wb")
        self._f.write(head + struct.pack("<I", zlib.crc32(head) & 0xFFFFFFFF))
        self.records = 0

    def append(self, channel, t_ns, payload):
        body = bytes([channel, 0, 0, 0]) + struct.pack("<qI", int(t_ns), len(payload)) + bytes(payload)
        self._f.write(b"REC1" + body + struct.pack("<I", zlib.crc32(body) & 0xFFFFFFFF))
        self.records += 1

    def close(self):
        self._f.close()


def sum_char(payload):
    """SCIP check character: (sum of the bytes & 0x3F) + 0x30."""
    return chr((sum(payload.encode("ascii")) & 0x3F) + 0x30)


def encode_chars(value, n):
    """value in n 6-bit characters, most significant first."""
    return "".join(chr(((value >> (6 * (n - 1 - i))) & 0x3F) + 0x30) for i in range(n))


def status_line(code):
    return code + sum_char(code) + "\n"


def info_reply(command, lines):
    """VV/PP/II: echo, 00 status, KEY:VALUE;sum lines, empty line."""
    out = command + "\n" + status_line("00")
    for line in lines:
        out += line + ";" + sum_char(line) + "\n"
    return out + "\n"


def startup_exchange(time_ms):
    """(command, reply) pairs of the usual start-up: QT, VV, PP, II, BM, MD."""
    vv = ["VEND:Hokuyo Automatic Co.,Ltd.", "PROD:SOKUIKI Sensor TOP-URG UTM-30LX", "FIRM:imported",
          "PROT:SCIP 2.0", "SERI:imported"]
    pp = ["MODL:UTM-30LX", "DMIN:%d" % DMIN_MM, "DMAX:%d" % DMAX_MM, "ARES:%d" % STEPS_PER_TURN, "AMIN:0",
          "AMAX:%d" % (STEPS - 1), "AFRT:%d" % FRONT_STEP, "SCAN:2400"]
    ii = ["MODL:UTM-30LX(Hokuyo Automatic Co.,Ltd.)", "LASR:OFF", "SCSP:Initial(2400[rpm])",
          "MESM:Measuring by Normal Mode", "SBPS:USB only", "TIME:%06X" % (time_ms & 0xFFFFFF),
          "STAT:Stable 000 no error."]
    plain = lambda c: c + "\n" + status_line("00") + "\n"
    return [("QT", plain("QT")), ("VV", info_reply("VV", vv)), ("PP", info_reply("PP", pp)),
            ("II", info_reply("II", ii)), ("BM", plain("BM")), (MD_REQUEST, plain(MD_REQUEST))]


def md_scan_reply(ranges_mm, time_ms):
    """One streamed MD scan: echo, 99 status, timestamp line, 3-char ranges in
    blocks of 64 characters, each with its sum, then the empty line."""
    if len(ranges_mm) != STEPS:
        raise ValueError("an MD0000-1080 scan has %d ranges, not %d" % (STEPS, len(ranges_mm)))
    stamp = encode_chars(time_ms & 0xFFFFFF, 4)
    out = [MD_REQUEST, "\n", status_line("99"), stamp, sum_char(stamp), "\n"]
    data = "".join(encode_chars(min(max(int(r), 0), (1 << 18) - 1), 3) for r in ranges_mm)
    for i in range(0, len(data), 64):
        block = data[i:i + 64]
        out += [block, sum_char(block), "\n"]
    out.append("\n")
    return "".join(out).encode("ascii")


def read_records(path, channels=None):
    """Yields (channel, t_ns, payload) of the intact records of a recording; a
    damaged stretch is stepped over to the next record whose crc holds (slog.md)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 20 or data[:8] != MAGIC:
        return
    (meta_len,) = struct.unpack_from("<I", data, 12)
    pos = 16 + meta_len + 4
    while pos + 24 <= len(data):
        if data[pos:pos + 4] == b"REC1":
            channel = data[pos + 4]
            t_ns, n = struct.unpack_from("<qI", data, pos + 8)
            end = pos + 20 + n
            if end + 4 <= len(data):
                (crc,) = struct.unpack_from("<I", data, end)
                if zlib.crc32(data[pos + 4:end]) & 0xFFFFFFFF == crc:
                    if channels is None or channel in channels:
                        yield channel, t_ns, data[pos + 20:end]
                    pos = end + 4
                    continue
        nxt = data.find(b"REC1", pos + 1)
        if nxt < 0:
            return
        pos = nxt
