/* SPDX-License-Identifier: MIT */
/* Empty: cffi knows size_t.  Lets the binding preprocess the public
 * headers without the system ones (host/python/ptcal/__init__.py). */
