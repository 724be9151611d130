"""Two threads forced to interleave inside calls, for tests that no state is shared between them."""

import sys
import threading


def in_two_threads(evaluate, inputs):
    """``[evaluate(inputs[0]), evaluate(inputs[1])]`` computed concurrently in two threads that switch
    every microsecond (``sys.setswitchinterval``), so that they interleave inside each call."""
    got = [None, None]

    def work(k):
        got[k] = evaluate(inputs[k])

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    return got
