import numpy as np

from mrher.dynamics import DynamicsEnsemble


def test_model_loss_decreases_on_a_fixed_batch():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(256, 6)).astype(np.float32)
    act = rng.uniform(-1, 1, (256, 2)).astype(np.float32)
    # a smooth dynamics: position moves by the action, the rest decays
    obs2 = obs.copy()
    obs2[:, :2] += 0.05 * act
    obs2[:, 2:] *= 0.9
    m = DynamicsEnsemble(6, 2, members=2, hidden=64, layers=2)
    m.update_normalizers(obs, obs2)
    before = [m.loss(obs, act, obs2, i).item() for i in range(2)]
    for _ in range(300):
        m.train_step(obs, act, obs2, rng)
    after = [m.loss(obs, act, obs2, i).item() for i in range(2)]
    assert all(a < 0.2 * b for a, b in zip(after, before, strict=True))
    err = np.abs(m.predict(obs, act) - obs2).mean()
    assert err < 0.2 * np.abs(obs2 - obs).mean()
