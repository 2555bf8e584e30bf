// The live view reads laminad's JSON through the documented schema
// (protocol/schema/lamina-api.schema.json, docs/API.md): every field the
// page's status, event and level handlers read must be one the schema
// defines, so a renamed field breaks this test, not the page.
// Run: node --test tests/protocol/view/schema_test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';

const root = new URL('../../../', import.meta.url);
const schema = JSON.parse(readFileSync(new URL('protocol/schema/lamina-api.schema.json', root)));
const app = readFileSync(new URL('protocol/view/app.js', root), 'utf8');
const defs = schema.$defs;

/// The body of `function name(...) { ... }` in app.js.
function body(name) {
  const start = app.indexOf(`function ${name}(`);
  assert.ok(start >= 0, `app.js has no function ${name}`);
  let depth = 0;
  for (let i = app.indexOf('{', start); i < app.length; i++) {
    if (app[i] === '{') depth++;
    if (app[i] === '}' && --depth === 0) return app.slice(start, i + 1);
  }
  throw new Error(`unbalanced function ${name}`);
}

/// The fields read as `variable.field` in `text` (method calls excluded).
function fieldsRead(text, variable) {
  const fields = new Set();
  for (const m of text.matchAll(new RegExp(`\\b${variable}\\.([A-Za-z_]+)\\b(?!\\s*\\()`, 'g'))) fields.add(m[1]);
  return fields;
}

const properties = (def) => new Set(Object.keys(def.properties || {}));

test('the status fields the page shows are in the schema', () => {
  const read = fieldsRead(body('renderStatus'), 'status');
  assert.ok(read.size >= 8, `only ${[...read]} read`);
  const known = properties(defs.status);
  for (const field of read) assert.ok(known.has(field), `the page reads status.${field}, the schema has no such field`);
});

test('the event fields the page reads are in the schema of their events', () => {
  const handler = body('onEvent');
  const known = new Set(['seq', 'type']);
  for (const [name, def] of Object.entries(defs))
    if (name.startsWith('event_')) for (const field of properties(def)) known.add(field);
  const read = fieldsRead(handler, 'event');
  assert.ok(read.has('type') && read.has('seq'), 'the handler reads no type or seq');
  for (const field of read) assert.ok(known.has(field), `the page reads event.${field}, no event has such a field`);
  // Every event type the page handles is one the schema knows.
  const types = new Set(defs.event.properties.type.enum);
  for (const m of handler.matchAll(/case '([a-z_]+)':/g)) assert.ok(types.has(m[1]), `the page handles '${m[1]}'`);
  for (const m of handler.matchAll(/event\.type === '([a-z_]+)'/g)) assert.ok(types.has(m[1]), `the page tests '${m[1]}'`);
});

test('the level fields the page draws are in the schema', () => {
  const level = properties(defs.level);
  const above = properties(defs.level.properties.transition_above.oneOf[1]);
  const contour = properties(defs.contour);
  for (const field of fieldsRead(body('levelColour') + body('refreshLevels'), 'level'))
    assert.ok(level.has(field), `the page reads level.${field}`);
  for (const field of fieldsRead(body('levelColour'), 'above')) assert.ok(above.has(field), `above.${field}`);
  for (const field of fieldsRead(body('refreshLevels'), 'contour')) assert.ok(contour.has(field), `contour.${field}`);
  // And the transition kinds it colours are the schema's.
  const kinds = new Set(defs.transition_kinds.items.enum);
  const coloured = app.match(/for \(const k of \[([^\]]*)\]\)/)[1].match(/'([^']+)'/g).map((k) => k.slice(1, -1));
  assert.ok(coloured.some((k) => kinds.has(k)));
  for (const k of coloured) if (!kinds.has(k)) assert.equal(k, 'croissant_donut', `the page colours an unknown kind '${k}'`);
});
