"""The paper's momentum observers (eqs. 5 and 20) and the wrench reconstruction at a known point
(eqs. 3, 22-26)."""
