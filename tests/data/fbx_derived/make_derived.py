#!/usr/bin/env python3
"""Derives the files of this folder from ../fbx (see README.md): run from this folder.

  python3 make_derived.py

* <name>_ascii.fbx: the binary FBX rewritten as FBX 7.4 ASCII, record for record (every
  record, property and array value kept; integers as written, reals with 17 significant
  digits; the binary-only FileId record and the binary footer left out).
* blender_279_sausage_zup_binary.fbx: the Blender 2.79 sausage with GlobalSettings declaring
  Z up (UpAxis 2, FrontAxis 1 with sign -1, CoordAxis 0: Blender's own Z-up convention)
  instead of Y up; nothing else changed (the same bytes but three integers).
"""
import struct
import zlib

SRC = '../fbx/'


def parse(data):
    """The record tree: [(name, props, children, prop_offsets)]; props are Python values."""
    version = struct.unpack_from('<I', data, 23)[0]
    wide = version >= 7500
    head = 25 if wide else 13

    def record(at):
        end, nprops, plen = struct.unpack_from('<QQQ' if wide else '<III', data, at)
        nlen = data[at + head - 1]
        if end == 0:
            return None, at + head
        name = data[at + head:at + head + nlen].decode()
        p = at + head + nlen
        props, offsets = [], []
        for _ in range(nprops):
            t = chr(data[p])
            offsets.append(p + 1)
            p += 1
            if t in 'SR':
                n = struct.unpack_from('<I', data, p)[0]
                v = ('S' if t == 'S' else 'R', data[p + 4:p + 4 + n])
                p += 4 + n
            elif t in 'YCIFDL':
                fmt = {'Y': '<h', 'C': '<B', 'I': '<i', 'F': '<f', 'D': '<d', 'L': '<q'}[t]
                v = (t, struct.unpack_from(fmt, data, p)[0])
                p += struct.calcsize(fmt)
            elif t in 'fdlib':
                n, enc, clen = struct.unpack_from('<III', data, p)
                raw = data[p + 12:p + 12 + clen]
                p += 12 + clen
                if enc:
                    raw = zlib.decompress(raw)
                fmt = {'f': 'f', 'd': 'd', 'l': 'q', 'i': 'i', 'b': 'B'}[t]
                v = ('array' + t, list(struct.unpack('<%d%s' % (n, fmt), raw)))
            else:
                raise ValueError('unknown property type %r at %d' % (t, p))
            props.append(v)
        children = []
        block = p < end  # a nested list (a null record at least): braces in ASCII, even if empty
        while p < end:
            child, p2 = record(p)
            if child is None:
                break
            children.append(child)
            p = p2
        return (name, props, children, offsets, block), end

    out, at = [], 27
    while at < len(data):
        r, at = record(at)
        if r is None:
            break
        out.append(r)
    return out


def real(x):
    s = repr(float(x))
    return s[:-2] if s.endswith('.0') else s


def value(prop):
    t, v = prop
    if t == 'S':
        if b'\x00\x01' in v:  # binary "Name\0\1Class" is ASCII "Class::Name"
            name, cls = v.split(b'\x00\x01', 1)
            v = cls + b'::' + name
        return '"' + v.decode('utf-8').replace('"', '&quot;') + '"'
    if t == 'C':
        return 'T' if v else 'F'
    if t in 'FD':
        return real(v)
    if t in 'YIL':
        return str(v)
    assert t.startswith('array')
    vals = [real(x) if t[-1] in 'fd' else str(x) for x in v]
    return '*%d {\n%%s\ta: %s\n%%s}' % (len(vals), ','.join(vals))


def write_ascii(tree, out):
    lines = ['; FBX 7.4.0 project file', '; converted from binary by tests/data/fbx_derived/make_derived.py', '']

    def emit(node, depth):
        name, props, children, _, block = node
        if any(t == 'R' for t, _ in props):
            return  # raw bytes (FileId) have no ASCII form
        ind = '\t' * depth
        vals = []
        for p in props:
            v = value(p)
            if '%s' in v:
                v = v % (ind, ind)
            vals.append(v)
        line = ind + name + ': ' + ', '.join(vals)
        if children or block or not props:
            lines.append(line + ' {')
            for c in children:
                emit(c, depth + 1)
            lines.append(ind + '}')
        else:
            lines.append(line)

    for node in tree:
        emit(node, 0)
    with open(out, 'w', newline='\n') as f:
        f.write('\n'.join(lines) + '\n')


def z_up(src, out):
    data = bytearray(open(src, 'rb').read())
    want = {'UpAxis': 2, 'FrontAxis': 1, 'FrontAxisSign': -1, 'CoordAxis': 0}
    done = set()
    for top in parse(bytes(data)):
        if top[0] != 'GlobalSettings':
            continue
        for p70 in top[2]:
            if p70[0] != 'Properties70':
                continue
            for p in p70[2]:
                key = p[1][0][1].decode()
                if key in want and p[1][-1][0] == 'I':
                    struct.pack_into('<i', data, p[3][-1], want[key])
                    done.add(key)
    assert done == set(want), done
    open(out, 'wb').write(bytes(data))


if __name__ == '__main__':
    for name in ('blender440_shape_weight_anim_7400_binary', 'maya_game_sausage_7500_binary_wiggle'):
        write_ascii(parse(open(SRC + name + '.fbx', 'rb').read()), name.replace('_binary', '') + '_ascii.fbx')
    z_up(SRC + 'blender_279_sausage_7400_binary.fbx', 'blender_279_sausage_zup_binary.fbx')
