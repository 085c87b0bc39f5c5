"""PyTorch peer of one nnddp training update (the same network and step).

Network 16 -> 200x3 -> 4 (ReLU, float64), squared loss, one minibatch of 10, dropout 0.01
after every hidden ReLU (training mode), then one optimiser step: AdaDelta (rho 0.9,
eps 1e-6, lr 1.0, the authors' settings) and Adam (lr 1e-3). One CPU thread.
Prints one JSON object with the median microseconds per update.
"""
import json
import timeit

import torch

torch.set_num_threads(1)
torch.set_default_dtype(torch.float64)


def network():
    torch.manual_seed(0)
    layers = []
    sizes = [16, 200, 200, 200, 4]
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(torch.nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers += [torch.nn.ReLU(), torch.nn.Dropout(0.01)]
    return torch.nn.Sequential(*layers).train()


def per_update_us(make_optimizer, repeats=7, number=200):
    net = network()
    opt = make_optimizer(net.parameters())
    x = torch.rand(10, 16) * 2 - 1
    y = torch.rand(10, 4) * 2 - 1

    def update():
        opt.zero_grad(set_to_none=False)
        loss = torch.mean((net(x) - y) ** 2)
        loss.backward()
        opt.step()

    for _ in range(50):
        update()
    times = timeit.repeat(update, repeat=repeats, number=number)
    times.sort()
    return times[len(times) // 2] / number * 1e6


def main():
    out = {
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "adadelta_update_us": per_update_us(lambda p: torch.optim.Adadelta(p, lr=1.0, rho=0.9, eps=1e-6)),
        "adam_update_us": per_update_us(lambda p: torch.optim.Adam(p, lr=1e-3)),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
