// API keys (admin): list, create (the secret is shown once), revoke.

import { getJSON, postJSON, del, enc, isAdmin, session, setApiKey, ROLE_ALLOWS } from './api.js';
import { h, clear, fmt, showError, showNotice, section } from './ui.js';

async function copy(text, button) {
  let ok = false;
  try {
    if (navigator.clipboard && window.isSecureContext) {
      await navigator.clipboard.writeText(text);
      ok = true;
    }
  } catch {
    ok = false;
  }
  if (!ok) {
    // http:// on another host is not a secure context: fall back to a selection copy
    const ta = h('textarea', { class: 'offscreen', readonly: true }, text);
    document.body.append(ta);
    ta.select();
    try {
      ok = document.execCommand('copy');
    } catch {
      ok = false;
    }
    ta.remove();
  }
  button.textContent = ok ? 'Copied' : 'Select and copy it by hand';
  setTimeout(() => { button.textContent = 'Copy'; }, 2500);
}

export async function render({ main, scope, navigate }) {
  const signal = scope.signal;
  if (!isAdmin()) {
    main.append(section('API keys', h('p', { class: 'refused', id: 'keys-refused' },
      `Managing keys needs an admin key; this tab's key has the ${session.role || 'unknown'} role, which can ${ROLE_ALLOWS[session.role] || 'not do this'}.`)));
    return;
  }
  const tbody = h('tbody', { id: 'keys-rows' });
  const secretBox = h('div', { id: 'key-secret-box' });
  const name = h('input', { id: 'key-name', required: true, placeholder: 'e.g. rover 1', size: 18 });
  const role = h('select', { id: 'key-role' }, ...['viewer', 'robot', 'admin'].map((r) => h('option', { value: r }, r)));
  const robot = h('input', { id: 'key-robot', placeholder: 'robot id', size: 14 });
  const robotField = h('label', { class: 'field', hidden: true }, h('span', {}, 'Robot id (the only one it may write as)'), robot);
  const expires = h('input', { type: 'datetime-local', id: 'key-expires', step: 1 });
  const roleHelp = h('p', { class: 'small muted', id: 'key-role-help' });
  const firstWarn = h('p', { class: 'warn', id: 'key-first-warning', hidden: true });
  const showRole = () => {
    robotField.hidden = role.value !== 'robot';
    robot.required = role.value === 'robot';
    roleHelp.textContent = `A ${role.value} key can ${ROLE_ALLOWS[role.value]}.`;
  };
  role.addEventListener('change', showRole);
  const create = h('button', { type: 'submit', id: 'key-create' }, 'Create key');
  const form = h('form', { class: 'card', id: 'key-form' },
    h('h2', {}, 'New API key'),
    h('div', { class: 'filters' },
      h('label', { class: 'field' }, h('span', {}, 'Name'), name),
      h('label', { class: 'field' }, h('span', {}, 'Role'), role),
      robotField,
      h('label', { class: 'field' }, h('span', {}, 'Expires (optional)'), expires),
      create),
    roleHelp, firstWarn, secretBox);
  main.append(section('API keys',
    h('p', { class: 'muted small' }, 'Keys are stored as hashes: a secret is shown once, when the key is made. Revoking takes effect at once.'),
    h('div', { class: 'table-wrap' }, h('table', { class: 'data', id: 'keys-table' },
      h('thead', {}, h('tr', {}, ...['Key id', 'Name', 'Role', 'Robot', 'Created', 'Expires', 'State', ''].map((t) => h('th', {}, t)))),
      tbody))), form);
  showRole();

  let keys = [];
  const load = async () => {
    const res = await getJSON('/v1/admin/keys', { signal });
    keys = res.keys;
    clear(tbody);
    if (!keys.length) tbody.append(h('tr', { class: 'empty' }, h('td', { colspan: 8 }, 'No keys: the server serves loopback callers as admin and listens on loopback only.')));
    const now = new Date().toISOString();
    for (const k of keys) {
      const expired = k.expires_at && k.expires_at < now;
      const state = k.revoked_at ? `revoked ${fmt.time(k.revoked_at)}` : expired ? 'expired' : 'active';
      const actions = h('td', {});
      if (!k.revoked_at) {
        const revoke = h('button', { type: 'button', class: 'small danger revoke', 'data-key': k.key_id }, 'Revoke…');
        revoke.addEventListener('click', () => {
          const self = k.key_id === session.keyId;
          const yes = h('button', { type: 'button', class: 'small danger revoke-confirm' }, self ? 'Revoke the key of this tab' : `Revoke ${k.name || k.key_id}`);
          const no = h('button', { type: 'button', class: 'small secondary' }, 'Cancel');
          const box = h('span', { class: 'confirm' }, yes, no);
          revoke.replaceWith(box);
          no.addEventListener('click', () => box.replaceWith(revoke));
          yes.addEventListener('click', async () => {
            yes.disabled = true;
            try {
              await del(`/v1/admin/keys/${enc(k.key_id)}`);
              showNotice(`Revoked key ${k.key_id} (${k.name}).`);
              await load();
            } catch (e) {
              showError(e, 'Revoking');
              yes.disabled = false;
            }
          });
        });
        actions.append(revoke);
      }
      tbody.append(h('tr', { class: `key-row ${k.revoked_at ? 'revoked' : ''}`, 'data-key': k.key_id },
        h('td', { class: 'mono' }, k.key_id),
        h('td', {}, k.name),
        h('td', {}, h('span', { class: `role role-${k.role}` }, k.role)),
        h('td', {}, k.robot_id || '—'),
        h('td', { class: 'time' }, fmt.time(k.created_at)),
        h('td', { class: 'time' }, k.expires_at ? fmt.time(k.expires_at) : 'never'),
        h('td', { class: 'key-state' }, state + (k.key_id === session.keyId ? ' · this tab' : '')),
        actions));
    }
    const active = keys.filter((k) => !k.revoked_at).length;
    firstWarn.hidden = active > 0;
    if (!active && !name.value) {
      role.value = 'admin';
      showRole();
    }
    firstWarn.textContent = 'This server has no keys yet. The first key turns authentication on: from then on every request needs a key. ' +
      'Make it an admin key and keep its secret — with only viewer or robot keys, a new admin key can only be made with the CLI on the database file.';
  };

  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    create.disabled = true;
    const wasOpen = session.authRequired === false && !keys.some((k) => !k.revoked_at);
    try {
      const body = { name: name.value.trim(), role: role.value };
      if (role.value === 'robot') body.robot_id = robot.value.trim();
      if (expires.value) body.expires_at = new Date(expires.value).toISOString();
      const res = await postJSON('/v1/admin/keys', body);
      const secret = h('code', { id: 'key-secret', class: 'secret' }, res.secret);
      const copyBtn = h('button', { type: 'button', id: 'key-copy', class: 'small' }, 'Copy');
      copyBtn.addEventListener('click', () => copy(res.secret, copyBtn));
      clear(secretBox).append(h('div', { class: 'secret-box' },
        h('p', {}, h('strong', {}, `Key ${res.key.key_id} (${res.key.role}) created. `), 'Its secret, shown only now:'),
        h('div', { class: 'row' }, secret, copyBtn),
        wasOpen ? h('p', { class: 'warn' }, 'Authentication is on now. ',
          res.key.role === 'admin' ? h('button', { type: 'button', id: 'key-adopt', onclick: () => { setApiKey(res.secret); navigate('#/keys'); location.reload(); } }, 'Sign in with this key') : 'Sign in with an admin key to manage keys.') : null));
      name.value = '';
      robot.value = '';
      expires.value = '';
      // with the first key the server wants a key from this tab too: keep the secret on screen
      if (!wasOpen) await load();
    } catch (err) {
      showError(err, 'Creating the key');
    } finally {
      create.disabled = false;
    }
  });

  await load();
}
