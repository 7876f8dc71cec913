"""Reference implementations the tests hold the shipped (compiled) code to.

Each algorithm the library runs in C for speed exists once in the shipped path; its Python statement
lives here, written for reading rather than speed, and the tests compare the two — exactly where the
arithmetic is the same operation for operation, within a stated tolerance where it is not.
"""
