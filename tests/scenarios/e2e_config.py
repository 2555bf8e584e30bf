#!/usr/bin/env python3
"""Writes a laminad config made from a shipped one with some keys replaced.

    e2e_config.py BASE OUT TABLE.KEY=VALUE ...

VALUE is TOML text ('"grbl"', '2.0', '[80, 80]'); an empty VALUE removes the
key. The base file's other lines (comments, order) are kept, so the scenario
runs the configuration a user would copy, changed only where it must be
(paths into a temporary folder, ports, the part, the scan's density). A key
missing from its table is added at the table's end; a missing table is added
at the end of the file. The result is parsed back (tomllib) before it is
written, and each replaced key must have been a one-line value.
"""
import re
import sys
import tomllib

HEADER = re.compile(r'^\s*\[([A-Za-z0-9_.\-]+)\]\s*(#.*)?$')
KEY = re.compile(r'^\s*([A-Za-z0-9_\-]+)\s*=')


def main(argv):
    if len(argv) < 3:
        sys.exit('usage: e2e_config.py BASE OUT TABLE.KEY=VALUE ...')
    base, out = argv[1], argv[2]
    overrides = {}
    for item in argv[3:]:
        name, sep, value = item.partition('=')
        if not sep or '.' not in name:
            sys.exit(f'e2e_config.py: bad override {item!r} (want TABLE.KEY=VALUE)')
        table, key = name.rsplit('.', 1)
        overrides.setdefault(table, {})[key] = value
    lines = open(base).read().splitlines()

    table = None
    done = set()
    result = []
    last_key_at = {}  # table -> index in result after its last line
    for line in lines:
        m = HEADER.match(line)
        if m:
            table = m.group(1)
            result.append(line)
            last_key_at[table] = len(result)
            continue
        m = KEY.match(line)
        if m and table in overrides and m.group(1) in overrides[table]:
            key = m.group(1)
            value = line.split('=', 1)[1].split('#', 1)[0].strip()
            if value.startswith('[') and not value.endswith(']'):
                sys.exit(f'e2e_config.py: {base}: {table}.{key} spans several lines; not supported')
            done.add((table, key))
            if overrides[table][key] != '':
                result.append(f'{key} = {overrides[table][key]}  # e2e')
                last_key_at[table] = len(result)
            continue
        result.append(line)
        if m and table is not None:
            last_key_at[table] = len(result)

    # Keys the base lacks, table by table (insert from the end so indices hold).
    additions = {}
    for t, keys in overrides.items():
        new = [f'{k} = {v}  # e2e' for k, v in keys.items() if (t, k) not in done and v != '']
        if new:
            additions[t] = new
    for t in sorted((t for t in additions if t in last_key_at), key=lambda t: -last_key_at[t]):
        at = last_key_at[t]
        result[at:at] = additions[t]
    for t, new in additions.items():
        if t not in last_key_at:
            result += ['', f'[{t}]'] + new

    text = '\n'.join(result) + '\n'
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        sys.exit(f'e2e_config.py: the config made from {base} does not parse: {e}')
    with open(out, 'w') as f:
        f.write(text)


if __name__ == '__main__':
    main(sys.argv)
