"""The paper's LSTM: the last 15 normalised samples in, the grasp state of the last out.

PyTorch is an optional extra (`pip install -e '.[lstm]'`), imported only when an LSTM is
built, trained or loaded. It trains on the CPU unless `device` names a GPU or is `auto`
and one is present. Seeded: the same seed, data and device give the same weights.
"""

import threading
import time

import numpy as np

from analysis.errors import AnalysisError, MissingExtraError
from analysis.settings import LSTMConfig
from analysis.windows import window_view

INSTALL_HINT = "pip install -e '.[lstm]'"
PREDICT_BATCH = 8192
_SEEDING = threading.Lock()


def torch_module():
    """`torch`, or a one-line error saying how to install it."""
    try:
        import torch
    except ImportError as e:
        raise MissingExtraError(
            f"the LSTM needs PyTorch, which is not installed: {INSTALL_HINT}"
        ) from e
    return torch


def has_torch() -> bool:
    try:
        torch_module()
    except MissingExtraError:
        return False
    return True


def _device(torch, name: str):
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise AnalysisError(
            f"device {name!r} asked for, but PyTorch sees no GPU; train on the cpu device"
        )
    return torch.device(name)


def build_net(n_inputs: int, n_classes: int, config: LSTMConfig):
    """The network: `layers` LSTM layers of `hidden` units, a linear head on the last step."""
    torch_module()  # a one-line error where PyTorch is missing
    import torch

    class GraspLSTM(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.lstm = torch.nn.LSTM(n_inputs, config.hidden, config.layers, batch_first=True)
            self.head = torch.nn.Linear(config.hidden, n_classes)

        def forward(self, x):
            out, _ = self.lstm(x)
            return self.head(out[:, -1])

    return GraspLSTM()


def _batch(torch, view, first, rows, device):
    block = np.ascontiguousarray(view[first[rows]].transpose(0, 2, 1))  # (batch, time, inputs)
    return torch.from_numpy(block).to(device)


def fit_lstm(
    X: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    n_classes: int,
    config: LSTMConfig,
    val: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    threads: int | None = None,
    log=lambda line: None,
):
    """Train on normalised rows; returns (state_dict on the CPU, history per epoch)."""
    torch = torch_module()
    if threads:
        torch.set_num_threads(threads)
    rng = np.random.default_rng(config.seed)
    device = _device(torch, config.device)
    if device.type == "cuda":
        torch.backends.cudnn.deterministic = True
        torch.backends.cudnn.benchmark = False
    # the initial weights come from torch's one global generator: fits in threads of one
    # process (a Dask worker's) take turns, so each draws them from its own seed
    with _SEEDING:
        torch.manual_seed(config.seed)
        net = build_net(X.shape[1], n_classes, config)
    net = net.to(device)
    # foreach: one kernel per step for all parameters; the same arithmetic as the
    # per-parameter loop (same weights bit for bit), in less time
    optimiser = torch.optim.Adam(net.parameters(), lr=config.lr, foreach=True)
    loss_fn = torch.nn.CrossEntropyLoss()
    view, first = window_view(X, groups, config.sequence)
    per_epoch = -(-len(X) // config.subsample)
    targets = torch.from_numpy(np.array(y, dtype=np.int64))  # a copy: y may be a read-only memmap
    history = []
    for epoch in range(config.epochs):
        start = time.perf_counter()
        net.train()
        order = rng.permutation(len(X))[:per_epoch]
        total = 0.0
        for s in range(0, len(order), config.batch):
            b = order[s : s + config.batch]
            optimiser.zero_grad()
            loss = loss_fn(net(_batch(torch, view, first, b, device)), targets[b].to(device))
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(b)
        entry = {"epoch": epoch + 1, "train_loss": total / max(1, len(order))}
        if val is not None:
            entry["val_loss"] = _loss(torch, net, *val, config, device)
        entry["seconds"] = time.perf_counter() - start
        history.append(entry)
        log(", ".join(f"{k} {v:.4g}" for k, v in entry.items()))
    state = {k: v.detach().cpu() for k, v in net.state_dict().items()}
    return state, history


def _loss(torch, net, X, y, groups, config, device) -> float:
    logits = _logits(torch, net, X, groups, config, device)
    target = torch.from_numpy(np.array(y, dtype=np.int64))
    return float(torch.nn.functional.cross_entropy(logits, target))


def _logits(torch, net, X, groups, config, device):
    net.eval()
    view, first = window_view(X, groups, config.sequence)
    out = []
    with torch.no_grad():
        for s in range(0, len(X), PREDICT_BATCH):
            rows = np.arange(s, min(s + PREDICT_BATCH, len(X)))
            out.append(net(_batch(torch, view, first, rows, device)).cpu())
    return torch.cat(out) if out else torch.empty((0, net.head.out_features))


def predict_lstm(
    state: dict,
    X: np.ndarray,
    groups: np.ndarray,
    n_classes: int,
    config: LSTMConfig,
    device: str = "cpu",
):
    """Class code of every row (unfiltered); `device` as in `LSTMConfig`."""
    torch = torch_module()
    device = _device(torch, device)
    net = build_net(X.shape[1], n_classes, config)
    net.load_state_dict(state)
    net.to(device)
    return _logits(torch, net, X, groups, config, device).argmax(dim=1).numpy().astype(np.int64)
