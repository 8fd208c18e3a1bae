"""Kernels of Dr.Jit's history compared by their code."""

import re


def kernel_code(kernel):
    """A kernel's code (an entry of ``dr.kernel_history()``) without its name and its
    loads' alignment: an input array made from numpy memory may be unaligned, and the
    LLVM backend then compiles its loads ``align 1``, a kernel of another hash for the
    same code."""
    code = kernel['ir'].getvalue()
    return re.sub(r'align \d+', 'align', re.sub(r'drjit_[0-9a-f]+', 'drjit', code))
