// The names of the variables that form the contract between the units (../shared/DESIGN.md, "The units"):
// the system file (resources/systems/*.ssd) connects units by these names, and the master, the pipeline
// steps and the tests look signals up by them. One definition here instead of string literals in each file.
// Each name is a char array, so it can be used wherever the literal was (a const char*, a std::string or
// std::string_view argument, a map key).
#pragma once

namespace dieselmpc::signals {

// DieselAirpath inputs (N_e also feeds EmissionsNN and HierarchicalMPC).
inline constexpr char N_e[] = "N_e";          // engine speed [rpm]
inline constexpr char w_inj[] = "w_inj";      // fuel per cylinder and cycle [mg/stroke]
inline constexpr char u_egr[] = "u_egr";      // EGR valve position [%], 0 = closed
inline constexpr char u_vgt[] = "u_vgt";      // VGT position [%], 100 = fully open

// DieselAirpath outputs.
inline constexpr char p_im[] = "p_im";          // intake-manifold pressure [kPa]
inline constexpr char p_em[] = "p_em";          // exhaust-manifold pressure [kPa]
inline constexpr char chi_egr[] = "chi_egr";    // EGR rate W_egr/(W_egr+W_c) [%]
inline constexpr char maf[] = "maf";            // fresh air through the compressor [g/s]
inline constexpr char W_egr[] = "W_egr";        // EGR mass flow [g/s]
inline constexpr char lambda_O[] = "lambda_O";  // oxygen-fuel ratio [1]
inline constexpr char x_O_im[] = "x_O_im";      // intake oxygen fraction [1]
inline constexpr char T_em[] = "T_em";          // exhaust-manifold temperature [K]
inline constexpr char n_t[] = "n_t";            // turbocharger speed [rpm]
inline constexpr char M_e[] = "M_e";            // brake torque [N.m]
inline constexpr char p_rail[] = "p_rail";      // rail pressure from the base maps [MPa]
inline constexpr char soi_main[] = "soi_main";  // main injection timing [deg BTDC]
inline constexpr char q_main[] = "q_main";      // main injection quantity [mm3/stroke]
inline constexpr char q_pilot[] = "q_pilot";    // pilot injection quantity [mm3/stroke]

// EmissionsNN and EmissionsPhysics outputs.
inline constexpr char NOx[] = "NOx";    // [ppm]
inline constexpr char soot[] = "soot";  // opacity [%]

// HierarchicalMPC inputs (besides N_e, p_im, chi_egr, NOx, soot) and outputs (besides u_egr, u_vgt).
inline constexpr char w_inj_trg[] = "w_inj_trg";      // fuel demand [mg/stroke]
inline constexpr char w_inj_adj[] = "w_inj_adj";      // EMPC-adjusted fuel [mg/stroke]
inline constexpr char p_im_trg[] = "p_im_trg";        // look-up target [kPa]
inline constexpr char chi_egr_trg[] = "chi_egr_trg";  // look-up target [%]
inline constexpr char p_im_adj[] = "p_im_adj";        // EMPC-adjusted target [kPa]
inline constexpr char chi_egr_adj[] = "chi_egr_adj";  // EMPC-adjusted target [%]

}  // namespace dieselmpc::signals
