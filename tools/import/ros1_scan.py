"""ROS 1 bags (format 2.0) read record by record, without their index.

Bags written by the rosbag of 2010 (ROS C Turtle) are format 2.0 like today's,
but their message definitions name `roslib/Header` where today's name
`std_msgs/Header`, and some carry index records whose stated lengths do not
match their contents. rosbags refuses both. This reader walks the chunks and
their records from the start of the file, trusts no index, and hands each
message to rosbags' ROS 1 deserializer of today's type of the same md5sum
(roslib/Header and std_msgs/Header are the same on the wire and in the md5sum).
"""
import bz2
import struct

MAGIC_V2 = b"#ROSBAG V2.0\n"
MAGIC_V12 = b"#ROSRECORD V1.2\n"
OP_MSG_DATA, OP_BAG_HEADER, OP_INDEX_DATA, OP_CHUNK, OP_CHUNK_INFO, OP_CONNECTION = 2, 3, 4, 5, 6, 7
MAX_HEADER = 1 << 24


class BagError(Exception):
    """What is wrong with the bag, in one line."""


class Truncated(BagError):
    """The file ends inside a record."""

    def __init__(self, message, offset):
        super().__init__(message)
        self.offset = offset


def parse_fields(buf, p, stop):
    """The name=value fields from p to stop, or None."""
    fields = {}
    while p < stop:
        if p + 4 > stop:
            return None
        (flen,) = struct.unpack_from("<I", buf, p)
        p += 4
        if flen == 0 or p + flen > stop:
            return None
        field = bytes(buf[p:p + flen])
        eq = field.find(b"=")
        if eq <= 0:
            return None
        fields[field[:eq].decode("ascii", "replace")] = field[eq + 1:]
        p += flen
    return fields


def parse_header(buf, pos, end):
    """(fields, position after the header) of the record header at pos, or None."""
    if pos + 4 > end:
        return None
    (n,) = struct.unpack_from("<I", buf, pos)
    if n < 5 or n > MAX_HEADER or pos + 4 + n + 4 > end:
        return None
    stop = pos + 4 + n
    fields = parse_fields(buf, pos + 4, stop)
    if fields is None or "op" not in fields or len(fields["op"]) != 1:
        return None
    return fields, stop


def records(buf, start, end, where):
    """Yields (fields, data, offset) from start to end. An index record whose stated
    data length does not match its count (12 bytes an entry) is walked over by
    whichever of the two leads to a readable next record."""
    pos = start
    while pos < end:
        parsed = parse_header(buf, pos, end)
        if parsed is None:
            if pos + 8 > end or (pos + 4 <= end and pos + 4 + struct.unpack_from("<I", buf, pos)[0] > end):
                raise Truncated("%s byte %d: the file ends inside a record header" % (where, pos), pos)
            raise BagError("%s byte %d: not a bag record" % (where, pos))
        fields, p = parsed
        (data_len,) = struct.unpack_from("<I", buf, p)
        p += 4
        op = fields["op"][0]
        candidates = [data_len]
        if op == OP_INDEX_DATA and "count" in fields and len(fields["count"]) == 4:
            by_count = 12 * struct.unpack("<I", fields["count"])[0]
            if by_count != data_len:
                candidates.append(by_count)
        for length in candidates:
            nxt = p + length
            if nxt == end or (nxt < end and parse_header(buf, nxt, end) is not None):
                break
        else:
            if p + data_len > end:
                raise Truncated("%s byte %d: a record of %d bytes runs past the end (%d bytes)" % (
                    where, pos, data_len, end), pos)
            raise BagError("%s byte %d: no record follows this one's %d bytes" % (where, pos, data_len))
        yield fields, memoryview(buf)[p:p + length], pos
        pos = p + length


def u32(fields, name, where):
    v = fields.get(name)
    if v is None or len(v) != 4:
        raise BagError("%s: record without a 4-byte %r field" % (where, name))
    return struct.unpack("<I", v)[0]


def decompress(kind, data, where):
    if kind in ("none", ""):
        return bytes(data)
    if kind == "bz2":
        return bz2.decompress(data)
    if kind == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    raise BagError("%s: chunk compression %r is not known" % (where, kind))


class Connection:
    def __init__(self, cid, topic, msgtype, md5sum, msgdef):
        self.id, self.topic, self.msgtype, self.md5sum, self.msgdef = cid, topic, msgtype, md5sum, msgdef


def read_bag(path):
    """(connections by id, [(conn id, t_ns, bytes)], offset where the file is cut
    or None) of a ROS 1 bag, index ignored; a cut file gives its intact chunks."""
    with open(path, "rb") as f:
        buf = f.read()
    if buf.startswith(MAGIC_V12):
        raise BagError("%s: ROS bag format 1.2 (ROS 0.5 to 1.0): only format 2.0 is read" % path)
    if not buf.startswith(MAGIC_V2):
        raise BagError("%s: not a ROS 1 bag (no '#ROSBAG V2.0' line)" % path)
    conns, messages = {}, []

    def connection(fields, data, where):
        cid = u32(fields, "conn", where)
        d = parse_fields(data, 0, len(data))
        if d is None:
            raise BagError("%s: connection %d has no readable definition" % (where, cid))
        get = lambda k: d.get(k, b"").decode("utf-8", "replace")
        conns.setdefault(cid, Connection(cid, fields.get("topic", b"").decode("utf-8", "replace") or get("topic"),
                                         get("type"), get("md5sum"), get("message_definition")))

    truncated = None
    top = records(buf, len(MAGIC_V2), len(buf), path)
    while True:
        try:
            fields, data, pos = next(top)
        except StopIteration:
            break
        except Truncated as e:
            truncated = e.offset
            break
        op = fields["op"][0]
        where = "%s byte %d" % (path, pos)
        if op == OP_CHUNK:
            kind = fields.get("compression", b"none").decode("ascii", "replace")
            chunk = decompress(kind, data, where)
            for cf, cd, cpos in records(chunk, 0, len(chunk), "%s (chunk at byte %d)" % (path, pos)):
                cop = cf["op"][0]
                cwhere = "%s chunk at byte %d, record at %d" % (path, pos, cpos)
                if cop == OP_CONNECTION:
                    connection(cf, cd, cwhere)
                elif cop == OP_MSG_DATA:
                    t = cf.get("time")
                    if t is None or len(t) != 8:
                        raise BagError("%s: message without an 8-byte time" % cwhere)
                    sec, nsec = struct.unpack("<II", t)
                    messages.append((u32(cf, "conn", cwhere), sec * 1_000_000_000 + nsec, bytes(cd)))
        elif op == OP_CONNECTION:
            connection(fields, data, where)
    if truncated is not None and not messages:
        raise BagError("%s: the file ends at byte %d inside a record, before any complete chunk" % (path, truncated))
    return conns, messages, truncated


class Ros1ScanReader:
    """The reader slant-import needs (connections, messages(), deserialize()), over read_bag()."""

    def __init__(self, path):
        from rosbags.typesys import Stores, get_typestore
        self.paths = [path]
        self.store = get_typestore(Stores.ROS1_NOETIC)
        by_id, self._messages, self.truncated = read_bag(path)
        self.connections = []
        for c in by_id.values():
            parts = c.msgtype.split("/")
            c.msgtype = "%s/msg/%s" % (parts[0], parts[-1]) if len(parts) >= 2 else c.msgtype
            self.connections.append(c)

    def messages(self, connections):
        wanted = {c.id: c for c in connections}
        for cid, t_ns, raw in sorted((m for m in self._messages if m[0] in wanted), key=lambda m: m[1]):
            yield wanted[cid], t_ns, raw

    def deserialize(self, raw, msgtype):
        return self.store.deserialize_ros1(raw, msgtype)

    def check_types(self, connections):
        """Today's definition of each type must be the bag's, on the wire (md5sum)."""
        for c in connections:
            if c.msgtype not in self.store.types:
                raise BagError("%s: topic %s has type %s, unknown" % (self.paths[0], c.topic, c.msgtype))
            _, md5 = self.store.generate_msgdef(c.msgtype, ros_version=1)
            if c.md5sum and c.md5sum != "*" and c.md5sum != md5:
                raise BagError("%s: topic %s: %s of another definition (md5sum %s, today's %s)" % (
                    self.paths[0], c.topic, c.msgtype, c.md5sum, md5))

    def close(self):
        pass
