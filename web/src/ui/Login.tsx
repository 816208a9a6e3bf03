// The login page of a server with authentication (docs/security.md): shown instead of
// the editor when the server answers 401. The session cookie the login sets is HttpOnly
// (the page never sees it); after a login the page loads again, logged in.
import { useEffect, useState, type FormEvent } from "react";
import { login, logout, whoAmI } from "../api/client";

export function Login({ onDone }: { onDone: () => void }) {
  const [user, setUser] = useState("");
  const [password, setPassword] = useState("");
  const [error, setError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);

  async function submit(e: FormEvent) {
    e.preventDefault();
    setBusy(true);
    setError(null);
    try {
      await login(user, password);
      onDone();
    } catch (err: unknown) {
      setError(err instanceof Error ? err.message : String(err));
      setBusy(false);
    }
  }

  return (
    <div className="login">
      <form onSubmit={submit} data-testid="login">
        <h1>Dualflow</h1>
        <p>This server needs a login.</p>
        <label>
          user
          <input data-testid="login-user" autoComplete="username" value={user} autoFocus onChange={(e) => setUser(e.target.value)} />
        </label>
        <label>
          password
          <input data-testid="login-password" type="password" autoComplete="current-password" value={password} onChange={(e) => setPassword(e.target.value)} />
        </label>
        <button data-testid="login-submit" type="submit" disabled={busy || !user || !password}>
          log in
        </button>
        {error && (
          <p className="login-error" data-testid="login-error" role="alert">
            {error}
          </p>
        )}
      </form>
    </div>
  );
}

/** The logged-in user and a way out, in the menu bar; nothing when auth is off. */
export function UserBadge() {
  const [user, setUser] = useState<string | null>(null);
  useEffect(() => {
    let live = true;
    whoAmI()
      .then((me) => live && setUser(me.user ?? null))
      .catch(() => undefined);
    return () => {
      live = false;
    };
  }, []);
  if (!user) return null;
  return (
    <span className="user" data-testid="user">
      {user}
      <button
        data-testid="logout"
        onClick={() => {
          logout()
            .catch(() => undefined)
            .finally(() => window.location.reload());
        }}
      >
        log out
      </button>
    </span>
  );
}
